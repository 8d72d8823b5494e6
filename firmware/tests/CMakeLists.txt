# Host build of the portable firmware logic (parser, ramps, limits, watchdog) and its unit tests.
cmake_minimum_required(VERSION 3.16)
project(telearm_fw_host CXX)
set(CMAKE_CXX_STANDARD 14)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)

find_package(GTest REQUIRED)
enable_testing()

set(FW_SRC ${CMAKE_CURRENT_SOURCE_DIR}/../src)
set(PORTABLE ${FW_SRC}/protocol.cpp ${FW_SRC}/limits.cpp ${FW_SRC}/controller.cpp)
get_filename_component(VECTORS ${CMAKE_CURRENT_SOURCE_DIR}/../../tests/vectors/protocol.json ABSOLUTE)

foreach(variant hold detach)
  add_executable(fw_tests_${variant} test_vectors.cpp test_units.cpp ${PORTABLE})
  target_include_directories(fw_tests_${variant} PRIVATE ${FW_SRC} ${CMAKE_CURRENT_SOURCE_DIR})
  target_compile_options(fw_tests_${variant} PRIVATE -Wall -Wextra -Werror -Wconversion -Wno-sign-conversion)
  target_compile_definitions(fw_tests_${variant} PRIVATE TELEARM_VECTORS="${VECTORS}")
  if(variant STREQUAL "hold")
    target_compile_definitions(fw_tests_${variant} PRIVATE TELEARM_TIMEOUT_HOLD=1)
  endif()
  target_link_libraries(fw_tests_${variant} PRIVATE GTest::gtest GTest::gtest_main)
  add_test(NAME fw_tests_${variant} COMMAND fw_tests_${variant})
endforeach()

# The exhaustive proof of the multiply-and-shift pulse map: optimised in every build type (1.8e9 cases).
add_executable(fw_pulse_map test_pulse_map.cpp ${FW_SRC}/limits.cpp)
target_include_directories(fw_pulse_map PRIVATE ${FW_SRC})
target_compile_options(fw_pulse_map PRIVATE -O2 -Wall -Wextra -Werror -Wconversion -Wno-sign-conversion)
target_link_libraries(fw_pulse_map PRIVATE GTest::gtest GTest::gtest_main)
add_test(NAME fw_pulse_map COMMAND fw_pulse_map)
