# find_package(voxdag COMPONENTS core format query) from an installed tree (issue 16 §5): the
# consumer builds and runs without the codec and mesh packages' targets. Needs the whole build
# (cmake --install), so run it after `cmake --build`; a few seconds.
# Not in the sanitizer build: its archives need the sanitizer runtimes, which a plain consumer
# does not link (the release suite runs it).
if(NOT VOXDAG_SANITIZE)
add_test(NAME Install.ConsumerOfCoreFormatQuery
  COMMAND ${CMAKE_COMMAND} -DBUILD=${PROJECT_BINARY_DIR} -DWORK=${CMAKE_CURRENT_BINARY_DIR}/install_consumer
          -DSOURCE=${PROJECT_SOURCE_DIR}/tests/install/consumer -DCXX=${CMAKE_CXX_COMPILER}
          -DVDAG=${PROJECT_SOURCE_DIR}/tests/data/format/v1/sphere16_counts.vdag
          -P ${PROJECT_SOURCE_DIR}/tests/install/consumer_test.cmake)
# find_package(voxdag COMPONENTS png): the PNG writer alone, with libpng and core only.
add_test(NAME Install.ConsumerOfPng
  COMMAND ${CMAKE_COMMAND} -DBUILD=${PROJECT_BINARY_DIR} -DWORK=${CMAKE_CURRENT_BINARY_DIR}/install_png
          -DSOURCE=${PROJECT_SOURCE_DIR}/tests/install/png_consumer -DCXX=${CMAKE_CXX_COMPILER}
          -P ${PROJECT_SOURCE_DIR}/tests/install/consumer_test.cmake)
endif()
