# cmake -DOUTPUT=assets.cpp -DWEB_DIR=dashboard/web -DFILES=index.html,app.js,... -P embed_assets.cmake
# Writes jetswarm::dashboard::assets(): every file of the page as bytes, so swarm-dashboard needs no
# files at run time. The content type comes from the extension.
string(REPLACE "," ";" FILES "${FILES}")
set(defs "")
set(table "")
set(n 0)
foreach(f IN LISTS FILES)
  file(READ "${WEB_DIR}/${f}" hex HEX)
  string(REGEX REPLACE "([0-9a-f][0-9a-f])" "0x\\1," bytes "${hex}")
  string(REGEX REPLACE "((0x..,){16})" "\\1\n    " bytes "${bytes}")
  get_filename_component(ext "${f}" LAST_EXT)
  set(type "application/octet-stream")
  if(ext STREQUAL ".html")
    set(type "text/html; charset=utf-8")
  elseif(ext STREQUAL ".js")
    set(type "text/javascript; charset=utf-8")
  elseif(ext STREQUAL ".css")
    set(type "text/css; charset=utf-8")
  elseif(ext STREQUAL ".svg")
    set(type "image/svg+xml")
  elseif(ext STREQUAL ".png")
    set(type "image/png")
  endif()
  string(APPEND defs "const std::uint8_t kAsset${n}[] = {\n    ${bytes}0x00};\n")
  string(APPEND table "    {\"/${f}\", \"${type}\", {kAsset${n}, sizeof kAsset${n} - 1}},\n")
  math(EXPR n "${n} + 1")
endforeach()
file(WRITE "${OUTPUT}.tmp"
  "// Generated from operator/dashboard/web/ by operator/dashboard/embed_assets.cmake; do not edit.\n"
  "#include <array>\n#include <cstdint>\n\n"
  "#include \"jetswarm/dashboard/assets.hpp\"\n\n"
  "namespace jetswarm::dashboard {\nnamespace {\n${defs}\n"
  "const std::array<Asset, ${n}> kAssets{{\n${table}}};\n}  // namespace\n\n"
  "std::span<const Asset> assets() { return kAssets; }\n\n}  // namespace jetswarm::dashboard\n")
file(COPY_FILE "${OUTPUT}.tmp" "${OUTPUT}" ONLY_IF_DIFFERENT)
file(REMOVE "${OUTPUT}.tmp")
