# Unit tests of the configuration: schema, loader errors and precedence, the Config
# object (hash, diff, --print-config), and the generated files being current.
scooter_add_gtest(config_test
  SOURCES
    schema_test.cpp
    loader_test.cpp
    config_object_test.cpp
    shipped_files_test.cpp
  LIBS scooter::config)
