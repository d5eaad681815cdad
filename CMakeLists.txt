cmake_minimum_required(VERSION 3.18)
project(flexarm LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)

option(FLEXARM_PYTHON "Build the Python extension module" ON)
option(FLEXARM_BENCH "Build the C++ benchmark executable" OFF)
option(FLEXARM_NATIVE "Compile for this machine's CPU (-march=native)" OFF)
option(FLEXARM_SUNDIALS "With FLEXARM_BENCH: build flexarm_cvode (SUNDIALS CVODE + KLU on the core, bench only)" OFF)

# Eigen 3.4: from the cmeel-eigen wheel (site-packages/cmeel.prefix) when present, else the system.
find_package(Python COMPONENTS Interpreter Development.Module QUIET)
if(Python_EXECUTABLE)
  # every cmeel.prefix on the interpreter's path (pip's isolated build environment included)
  execute_process(
    COMMAND "${Python_EXECUTABLE}" -c
            "import os, sys; print(';'.join(p for p in (os.path.join(d, 'cmeel.prefix') for d in sys.path if d) if os.path.isdir(p)), end='')"
    OUTPUT_VARIABLE FLEXARM_CMEEL_PREFIX ERROR_QUIET)
  if(FLEXARM_CMEEL_PREFIX)
    list(APPEND CMAKE_PREFIX_PATH ${FLEXARM_CMEEL_PREFIX})
  endif()
endif()
find_package(Eigen3 CONFIG REQUIRED)
if(Eigen3_VERSION VERSION_LESS 3.4)
  message(FATAL_ERROR "flexarm needs Eigen >= 3.4, found ${Eigen3_VERSION}")
endif()
message(STATUS "flexarm: Eigen ${Eigen3_VERSION} from ${Eigen3_DIR}")

# The core: a static library with no Python in it. Flags are usage requirements, so every target
# that links it compiles the same way.
# Every plant's folder (cpp/src/plants/<kind>/): a new plant is its files and one registry line.
file(GLOB FLEXARM_PLANT_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/cpp/src/plants/*/*.cpp)
add_library(flexarm_core STATIC
  # core: configuration, errors, the plant interface, disturbance courses
  cpp/src/core/config.cpp
  cpp/src/core/plant.cpp
  cpp/src/core/disturbance.cpp
  # control: the law interface, compiled laws, the RBF network, the control stage
  cpp/src/control/controller.cpp
  cpp/src/control/linear_law.cpp
  cpp/src/control/rbf.cpp
  cpp/src/control/control_stage.cpp
  # plants: the registry (one line per plant) and one folder per plant, its model and its laws
  cpp/src/plants/registry.cpp
  ${FLEXARM_PLANT_SOURCES}
  # the closed loop y' = F(t, y)
  cpp/src/system.cpp
  # integrators: the schemes, the Jacobian probe, the iteration matrix, the linear solvers, stability
  cpp/src/integrators/bordered.cpp
  cpp/src/integrators/jacobian.cpp
  cpp/src/integrators/linear_solver.cpp
  cpp/src/integrators/iteration_matrix.cpp
  cpp/src/integrators/explicit.cpp
  cpp/src/integrators/trapezoidal.cpp
  cpp/src/integrators/error_controlled.cpp
  cpp/src/integrators/adaptive.cpp
  cpp/src/integrators/radau.cpp
  cpp/src/integrators/dop853.cpp
  cpp/src/integrators/stability.cpp
  # the simulator: state, steps, runs, records
  cpp/src/simulator.cpp
  # batches: many closed loops stepped by one call over a pool of threads
  cpp/src/batch/env_batch.cpp)
target_include_directories(flexarm_core PUBLIC cpp/include)
find_package(Threads REQUIRED)
target_link_libraries(flexarm_core PUBLIC Eigen3::Eigen Threads::Threads)
target_compile_features(flexarm_core PUBLIC cxx_std_17)
if(CMAKE_CXX_COMPILER_ID MATCHES "GNU|Clang")
  target_compile_options(flexarm_core PRIVATE -Wall -Wextra)
  target_compile_options(flexarm_core PUBLIC -fno-fast-math)
  if(FLEXARM_NATIVE)
    target_compile_options(flexarm_core PUBLIC -march=native)
  endif()
endif()
# Complex arithmetic of Radau's complex iteration matrix without the C99 Annex G rescue of infinite and
# NaN products (a library call per multiplication): a NaN still propagates, and the integrator rejects it.
include(CheckCXXCompilerFlag)
check_cxx_compiler_flag(-fcx-limited-range FLEXARM_HAS_CX_LIMITED_RANGE)
if(FLEXARM_HAS_CX_LIMITED_RANGE)
  set_source_files_properties(cpp/src/integrators/bordered.cpp cpp/src/integrators/linear_solver.cpp
    cpp/src/integrators/iteration_matrix.cpp cpp/src/integrators/radau.cpp
    PROPERTIES COMPILE_OPTIONS -fcx-limited-range)
endif()

if(FLEXARM_PYTHON)
  find_package(pybind11 CONFIG REQUIRED)
  pybind11_add_module(_core cpp/bindings/module.cpp)
  target_link_libraries(_core PRIVATE flexarm_core)
  install(TARGETS _core DESTINATION flexarm)
endif()

if(FLEXARM_BENCH)
  add_executable(flexarm_bench bench/bench.cpp bench/kernel.cpp)
  target_link_libraries(flexarm_bench PRIVATE flexarm_core)
endif()

# Bench only: SUNDIALS CVODE with its sparse KLU solver on the core's right-hand side
# (bench/cvode_native.cpp, the natively linked peer of bench/work_precision.py). Skipped, with a
# message, where SUNDIALS is not installed.
if(FLEXARM_BENCH AND FLEXARM_SUNDIALS)
  find_path(SUNDIALS_INCLUDE cvode/cvode.h)
  find_library(SUNDIALS_CVODE sundials_cvode)
  find_library(SUNDIALS_NVEC sundials_nvecserial)
  find_library(SUNDIALS_KLU sundials_sunlinsolklu)
  find_library(SUNDIALS_SPARSE sundials_sunmatrixsparse)
  find_library(KLU_LIBRARY klu)
  if(SUNDIALS_INCLUDE AND SUNDIALS_CVODE AND SUNDIALS_NVEC AND SUNDIALS_KLU AND SUNDIALS_SPARSE AND KLU_LIBRARY)
    find_path(SUITESPARSE_INCLUDE klu.h PATH_SUFFIXES suitesparse)
    add_executable(flexarm_cvode bench/cvode_native.cpp)
    target_include_directories(flexarm_cvode PRIVATE ${SUNDIALS_INCLUDE} ${SUITESPARSE_INCLUDE})
    target_link_libraries(flexarm_cvode PRIVATE flexarm_core ${SUNDIALS_CVODE} ${SUNDIALS_KLU} ${SUNDIALS_SPARSE}
                          ${SUNDIALS_NVEC} ${KLU_LIBRARY})
  else()
    message(STATUS "FLEXARM_SUNDIALS: SUNDIALS with KLU not found: flexarm_cvode is not built")
  endif()
endif()
