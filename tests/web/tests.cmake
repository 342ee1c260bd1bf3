voxdag_test(voxdag_web_tests web/server_test.cpp)
target_link_libraries(voxdag_web_tests PRIVATE PkgConfig::HTTPLIB)
add_dependencies(voxdag_web_tests voxdag_cli)  # the CLI cases run the voxdag binary

# Headless-browser tests (tests/web/browser_test.sh, docs/web.md): chromium + node, no GPU.
# They skip (exit 77) without chromium or node, and in the sanitizer build, whose instrumented
# server is not what they test (the server's own tests above run there).
add_executable(voxdag_image_compare web/image_compare.cpp)
find_program(VOXDAG_NODE node)
if(VOXDAG_NODE)
  add_test(NAME web_modules COMMAND ${VOXDAG_NODE} ${PROJECT_SOURCE_DIR}/tests/web/modules_test.mjs
                                    $<TARGET_FILE:voxdag_cli>)
endif()
foreach(suite demo shared export)
  add_test(NAME web_browser_${suite}
           COMMAND ${PROJECT_SOURCE_DIR}/tests/web/browser_test.sh $<TARGET_FILE:voxdag_cli>
                   $<TARGET_FILE:voxdag_image_compare> ${suite})
  set_tests_properties(web_browser_${suite} PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 900
                       RUN_SERIAL TRUE)
  if(VOXDAG_SANITIZE)
    set_tests_properties(web_browser_${suite} PROPERTIES ENVIRONMENT VOXDAG_SKIP_BROWSER=1)
  endif()
endforeach()
