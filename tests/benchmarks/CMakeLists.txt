# Offline communication model (docs/performance.md): ghost counts per part of any scene for any
# part count, from the partitioner's actual output, without MPI ranks.
add_executable(icepd_ghost_model ${CMAKE_CURRENT_SOURCE_DIR}/ghost-model/ghost_model.cpp)
target_link_libraries(icepd_ghost_model PRIVATE icepd_app)
target_compile_options(icepd_ghost_model PRIVATE ${ICEPD_WARNINGS})

find_package(benchmark)
if(benchmark_FOUND)
  file(GLOB BENCH_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
  if(BENCH_SOURCES)
    add_executable(icepd_kernels ${BENCH_SOURCES})
    target_link_libraries(icepd_kernels PRIVATE icepd_app benchmark::benchmark)
    target_compile_options(icepd_kernels PRIVATE ${ICEPD_WARNINGS})
    # Default location of tests/benchmarks/plate.yaml (ICEPD_SOURCE_DIR overrides it).
    target_compile_definitions(icepd_kernels PRIVATE ICEPD_BENCH_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
  endif()
else()
  message(STATUS "icepd: Google Benchmark not found (Debian 'libbenchmark-dev'); kernels not built")
endif()
