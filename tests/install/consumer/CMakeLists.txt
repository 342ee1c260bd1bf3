# A consumer of an installed voxdag that asks for the components with no codec or mesh library
# (tests/install/consumer_test.cmake configures it against a fresh install tree).
cmake_minimum_required(VERSION 3.25)
project(voxdag_consumer LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
find_package(voxdag REQUIRED COMPONENTS core format query)
# The config must not have looked for what these components do not need.
foreach(t PkgConfig::IMAGE_CODECS PkgConfig::PNG PkgConfig::HTTPLIB assimp::assimp
          meshoptimizer::meshoptimizer spdlog::spdlog)
  if(TARGET ${t})
    message(FATAL_ERROR "find_package(voxdag COMPONENTS core format query) brought ${t}")
  endif()
endforeach()
add_executable(consumer main.cpp)
target_link_libraries(consumer PRIVATE voxdag::query)
