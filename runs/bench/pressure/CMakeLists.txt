# Pressure-solver benchmark (docs/pressure.md): bench_pressure, driven by run.sh.
add_executable(bench_pressure bench_pressure.c)
target_link_libraries(bench_pressure PRIVATE gritcore)
