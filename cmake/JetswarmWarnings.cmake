# Warnings on and fatal for our own targets; sanitizers for every target when asked.
add_library(jetswarm_warnings INTERFACE)
target_compile_options(jetswarm_warnings INTERFACE
  -Wall -Wextra -Wpedantic -Wshadow -Wconversion -Wsign-conversion
  -Wnon-virtual-dtor -Wold-style-cast -Wcast-align -Woverloaded-virtual
  -Wdouble-promotion -Wformat=2 -Wimplicit-fallthrough)
# GCC 12's -Wrestrict fires inside libstdc++'s inlined std::string operator+ at -O2/-O3 (GCC bug 105329, a
# false positive): off for GCC 12 only, so that a string concatenation is never a build error.
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU" AND CMAKE_CXX_COMPILER_VERSION VERSION_GREATER_EQUAL 12
   AND CMAKE_CXX_COMPILER_VERSION VERSION_LESS 13)
  target_compile_options(jetswarm_warnings INTERFACE -Wno-restrict)
endif()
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
