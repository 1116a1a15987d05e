# The compiled engine of kinoreach (cpp/). `pip install .` builds the Python module
# kinoreach._core through scikit-build-core; configured by hand with
# -DKINOREACH_TESTS=ON (and -DKINOREACH_SANITIZE=ON) it builds the C++ unit tests alone,
# without Python (.ci/sanitize runs them under ASan + UBSan).
cmake_minimum_required(VERSION 3.18...3.31)
project(kinoreach_engine LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(KINOREACH_TESTS "Build the C++ unit tests (cpp/tests)" OFF)
option(KINOREACH_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)

# the engine's own code: every warning is an error; no fused multiply-add, so the kernels
# round as the NumPy reference does (bit-for-bit differential tests)
function(kinoreach_strict target)
  target_compile_options(${target} PRIVATE -Wall -Wextra -Wpedantic -Werror -ffp-contract=off)
endfunction()

if(KINOREACH_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-sanitize-recover=all
                      -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined -fno-sanitize-recover=all)
endif()

add_library(kinoreach_kernels STATIC cpp/src/path_dynamics.cpp cpp/src/candidates.cpp
            cpp/src/closed_form.cpp cpp/src/extreme.cpp cpp/src/columns.cpp
            cpp/src/condition.cpp cpp/src/slopes.cpp
            cpp/src/controller.cpp cpp/src/closed_loop.cpp)
target_include_directories(kinoreach_kernels PUBLIC cpp/include)
kinoreach_strict(kinoreach_kernels)

if(SKBUILD)
  find_package(Python 3.11 REQUIRED COMPONENTS Interpreter Development.Module
               ${SKBUILD_SABI_COMPONENT})
  find_package(nanobind CONFIG REQUIRED)
  nanobind_add_module(_core NOMINSIZE cpp/bindings.cpp cpp/bind_sets.cpp cpp/bind_control.cpp)
  target_link_libraries(_core PRIVATE kinoreach_kernels)
  kinoreach_strict(_core)
  install(TARGETS _core LIBRARY DESTINATION kinoreach)
endif()

if(KINOREACH_TESTS)
  enable_testing()
  add_executable(test_kernels cpp/tests/test_kernels.cpp)
  target_link_libraries(test_kernels PRIVATE kinoreach_kernels)
  kinoreach_strict(test_kernels)
  add_test(NAME kernels COMMAND test_kernels)
  add_executable(test_extreme cpp/tests/test_extreme.cpp)
  target_link_libraries(test_extreme PRIVATE kinoreach_kernels)
  kinoreach_strict(test_extreme)
  add_test(NAME extreme COMMAND test_extreme)
  add_executable(test_control cpp/tests/test_control.cpp)
  target_link_libraries(test_control PRIVATE kinoreach_kernels)
  kinoreach_strict(test_control)
  add_test(NAME control COMMAND test_control)
  add_executable(test_sets cpp/tests/test_sets.cpp)
  target_link_libraries(test_sets PRIVATE kinoreach_kernels)
  kinoreach_strict(test_sets)
  add_test(NAME sets COMMAND test_sets)
endif()
