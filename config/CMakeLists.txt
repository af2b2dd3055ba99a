# config: the configuration schema, loader and effective Config (DESIGN.md section 8),
# and scooter-config-doc, which prints the reference generated from the schema.
scooter_add_library(config
  SOURCES
    schema.cpp
    value.cpp
    config.cpp
    loader.cpp
    reference.cpp
  PRIVATE_DEPS
    tomlplusplus::tomlplusplus)

scooter_add_executable(scooter-config-doc
  SOURCES scooter_config_doc.cpp
  DEPS scooter::config)
