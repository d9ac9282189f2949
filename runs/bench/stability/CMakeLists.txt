# Stability stress test of the compressible pressure (docs/compressible.md): bench_stability, driven by run.sh.
add_executable(bench_stability bench_stability.c)
target_link_libraries(bench_stability PRIVATE gritcore)
