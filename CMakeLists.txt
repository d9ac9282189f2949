cmake_minimum_required(VERSION 3.18)
project(grit VERSION 0.1.0 LANGUAGES C)

set(CMAKE_C_STANDARD 11)
set(CMAKE_C_STANDARD_REQUIRED ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_C_FLAGS_RELEASE "-O3 -DNDEBUG")
option(GRIT_NATIVE "Compile for this CPU (-march=native)" OFF)
option(GRIT_SANITIZE "Build with AddressSanitizer and UBSan" OFF)

find_package(PkgConfig REQUIRED)
pkg_check_modules(PETSC REQUIRED IMPORTED_TARGET PETSc)
pkg_check_modules(HDF5 REQUIRED IMPORTED_TARGET hdf5-openmpi)
find_package(MPI REQUIRED COMPONENTS C)
# Debian's numpy/h5py/petsc4py belong to /usr/bin/python3, not to a pyenv first on PATH
set(Python3_EXECUTABLE /usr/bin/python3 CACHE FILEPATH "Python with Debian's numpy, h5py, petsc4py")
find_package(Python3 REQUIRED COMPONENTS Interpreter)

# the layers, bottom up: util <- dem <- fluid <- io <- run <- main (docs/design.md)
add_library(gritcore STATIC
  src/util/options.c src/util/error.c src/util/fs.c src/util/mem.c src/util/hash.c src/util/state.c
  src/dem/params.c src/dem/grains.c src/dem/domain.c src/dem/contact.c src/dem/events.c src/dem/engine.c
  src/fluid/events.c src/fluid/deposit.c src/fluid/schedule.c src/fluid/forces.c src/fluid/pressure.c src/fluid/bdf2.c src/fluid/compress.c src/fluid/fluid.c
  src/io/snapshot.c src/io/checkpoint.c src/io/seal.c src/io/owner.c
  src/run/options.c src/run/guard.c src/run/stop.c src/run/inject.c src/run/init.c src/run/monitor.c src/run/sim.c)
target_include_directories(gritcore PUBLIC src)
target_link_libraries(gritcore PUBLIC PkgConfig::PETSC PkgConfig::HDF5 MPI::MPI_C m)
target_compile_options(gritcore PRIVATE -Wall -Wextra -Wno-unused-parameter)
if(GRIT_NATIVE)
  target_compile_options(gritcore PUBLIC -march=native)
endif()
if(GRIT_SANITIZE)
  target_compile_options(gritcore PUBLIC -fsanitize=address,undefined -fno-omit-frame-pointer)
  target_link_options(gritcore PUBLIC -fsanitize=address,undefined)
endif()

add_executable(grit src/main.c)
target_link_libraries(grit PRIVATE gritcore)

enable_testing()
add_subdirectory(tests)
add_subdirectory(runs/bench/pressure)
add_subdirectory(runs/bench/stability)
