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

# /etc/scooterd/scooterd.toml (with --prefix /usr; <prefix>/etc otherwise), never over an
# existing one: then the shipped file goes beside it as scooterd.toml.dist.
install(CODE "set(scooter_config_file \"${CMAKE_CURRENT_SOURCE_DIR}/scooterd.toml\")")
install(CODE [=[
  if(CMAKE_INSTALL_PREFIX STREQUAL "/usr")
    set(scooter_etc "/etc/scooterd")
  else()
    set(scooter_etc "${CMAKE_INSTALL_PREFIX}/etc/scooterd")
  endif()
  set(scooter_name scooterd.toml)
  if(EXISTS "$ENV{DESTDIR}${scooter_etc}/scooterd.toml")
    set(scooter_name scooterd.toml.dist)
    message(STATUS "Keeping $ENV{DESTDIR}${scooter_etc}/scooterd.toml; the shipped one is "
                   "${scooter_name}")
  endif()
  file(INSTALL DESTINATION "${scooter_etc}" TYPE FILE RENAME ${scooter_name}
       FILES "${scooter_config_file}")
]=])
install(FILES scooter.dbc DESTINATION ${CMAKE_INSTALL_DOCDIR})
