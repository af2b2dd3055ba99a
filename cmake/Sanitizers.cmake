# Sanitizer builds (presets asan and tsan) apply to every target, dependencies included.
if(SCOOTER_SANITIZE)
  add_compile_options(-fsanitize=${SCOOTER_SANITIZE} -fno-omit-frame-pointer
                      -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=${SCOOTER_SANITIZE})
endif()
