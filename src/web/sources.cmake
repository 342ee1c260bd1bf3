# The browser viewer: web/ assets embedded at build time (cmake/embed_web_assets.cmake), the site
# table, export-web and the `voxdag view` HTTP server (cpp-httplib, Debian
# libcpp-httplib-dev, a compiled library there: pkg-config cpp-httplib).
pkg_check_modules(HTTPLIB REQUIRED IMPORTED_TARGET cpp-httplib)
file(GLOB VOXDAG_WEB_ASSETS CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/web/*.html
     ${PROJECT_SOURCE_DIR}/web/*.js ${PROJECT_SOURCE_DIR}/web/*.glsl ${PROJECT_SOURCE_DIR}/web/*.css)
set(VOXDAG_WEB_ASSETS_CPP ${PROJECT_BINARY_DIR}/generated/web_assets_data.cpp)
add_custom_command(
  OUTPUT ${VOXDAG_WEB_ASSETS_CPP}
  COMMAND ${CMAKE_COMMAND} -DOUT=${VOXDAG_WEB_ASSETS_CPP} "-DFILES=${VOXDAG_WEB_ASSETS}"
          -P ${PROJECT_SOURCE_DIR}/cmake/embed_web_assets.cmake
  DEPENDS ${VOXDAG_WEB_ASSETS} ${PROJECT_SOURCE_DIR}/cmake/embed_web_assets.cmake
  COMMENT "Embedding the viewer's assets (web/)"
  VERBATIM)
target_sources(voxdag_web PRIVATE
  src/web/server.cpp
  src/web/site.cpp
  ${VOXDAG_WEB_ASSETS_CPP})
find_package(Threads REQUIRED)
target_link_libraries(voxdag_web PUBLIC voxdag_query voxdag_render
                      PRIVATE ${VOXDAG_HEADER_ONLY} PkgConfig::HTTPLIB Threads::Threads)
