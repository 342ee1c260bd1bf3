# Installs the library of the build tree BUILD (install component Development) into WORK/prefix,
# configures and builds the consumer project SOURCE against it, and runs it on VDAG (or, without
# VDAG, with a PNG path to write). Run as a ctest test (tests/install/tests.cmake).
file(REMOVE_RECURSE ${WORK})
function(run)
  execute_process(COMMAND ${ARGN} RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE out)
  if(NOT rc EQUAL 0)
    message(FATAL_ERROR "failed (${rc}): ${ARGN}\n${out}")
  endif()
  message("${out}")
endfunction()
run(${CMAKE_COMMAND} --install ${BUILD} --prefix ${WORK}/prefix --component Development)
run(${CMAKE_COMMAND} -S ${SOURCE} -B ${WORK}/build -G Ninja -DCMAKE_BUILD_TYPE=Release
    -DCMAKE_PREFIX_PATH=${WORK}/prefix -DCMAKE_CXX_COMPILER=${CXX})
run(${CMAKE_COMMAND} --build ${WORK}/build)
if(DEFINED VDAG)
  run(${WORK}/build/consumer ${VDAG} 8 8 1)  # an occupied voxel (voxdag query: 128 128 16)
else()
  run(${WORK}/build/consumer ${WORK}/out.png)
endif()
