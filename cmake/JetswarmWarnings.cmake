# Warnings on and fatal for our own targets; sanitizers for every target when asked.
add_library(jetswarm_warnings INTERFACE)
target_compile_options(jetswarm_warnings INTERFACE
  -Wall -Wextra -Wpedantic -Wshadow -Wconversion -Wsign-conversion
  -Wnon-virtual-dtor -Wold-style-cast -Wcast-align -Woverloaded-virtual
  -Wdouble-promotion -Wformat=2 -Wimplicit-fallthrough)
if(JETSWARM_WERROR)
  target_compile_options(jetswarm_warnings INTERFACE -Werror)
endif()

if(JETSWARM_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
endif()

# jetswarm_target(NAME): apply the project's warnings to one of our targets.
function(jetswarm_target name)
  target_link_libraries(${name} PRIVATE jetswarm_warnings)
endfunction()
