# Unit and verification tests. 2-rank tests run under mpiexec -n 2.
set(MPIEXEC_ARGS --oversubscribe)
function(grit_test name)
  add_executable(${name} ${name}.c)
  target_link_libraries(${name} PRIVATE gritcore)
endfunction()

grit_test(test_collision)
add_test(NAME collision COMMAND test_collision)

grit_test(test_neighbors)
add_test(NAME neighbors_1rank COMMAND test_neighbors)
add_test(NAME neighbors_2ranks_2x1 COMMAND ${MPIEXEC_EXECUTABLE} ${MPIEXEC_ARGS} -n 2 $<TARGET_FILE:test_neighbors> -da_processors_x 2 -da_processors_y 1)
add_test(NAME neighbors_2ranks_1x2 COMMAND ${MPIEXEC_EXECUTABLE} ${MPIEXEC_ARGS} -n 2 $<TARGET_FILE:test_neighbors> -da_processors_x 1 -da_processors_y 2)
add_test(NAME neighbors_3ranks_3x1 COMMAND ${MPIEXEC_EXECUTABLE} ${MPIEXEC_ARGS} -n 3 $<TARGET_FILE:test_neighbors> -da_processors_x 3 -da_processors_y 1)

grit_test(test_fluid)
add_test(NAME fluid_1rank COMMAND test_fluid)
add_test(NAME fluid_2ranks COMMAND ${MPIEXEC_EXECUTABLE} ${MPIEXEC_ARGS} -n 2 $<TARGET_FILE:test_fluid>)

grit_test(test_janssen)
add_test(NAME janssen COMMAND test_janssen)

foreach(case parallel migration roundtrip packing pack badoptions fluid_parallel compressible scenes cache restart restart_compressible crash signals guards diskfull
             ownership damage largegrains validation stop viscous_friction assembly)
  add_test(NAME ${case} COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/grit_cases.py ${case}
           --grit $<TARGET_FILE:grit> --mpiexec ${MPIEXEC_EXECUTABLE} --workdir ${CMAKE_CURRENT_BINARY_DIR}/work)
endforeach()

# docs/options.md is current and every grit option has its allowed range
add_test(NAME options_doc COMMAND ${Python3_EXECUTABLE} ${PROJECT_SOURCE_DIR}/scripts/gen_options_doc.py $<TARGET_FILE:grit> --check
         WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})

# Python analysis package
add_test(NAME python_analysis COMMAND ${Python3_EXECUTABLE} -m pytest -q ${PROJECT_SOURCE_DIR}/python/tests
         WORKING_DIRECTORY ${PROJECT_SOURCE_DIR}/python)

# ---- pressure solver (GritPressure, src/pressure.c; docs/pressure.md) ----
grit_test(test_poisson)
add_test(NAME poisson_1rank COMMAND test_poisson)
add_test(NAME poisson_2ranks_2x1 COMMAND ${MPIEXEC_EXECUTABLE} ${MPIEXEC_ARGS} -n 2 $<TARGET_FILE:test_poisson> -poisson_px 2 -poisson_py 1)
add_test(NAME poisson_2ranks_1x2 COMMAND ${MPIEXEC_EXECUTABLE} ${MPIEXEC_ARGS} -n 2 $<TARGET_FILE:test_poisson> -poisson_px 1 -poisson_py 2)
# ---- end pressure solver ----

# ---- compressible pressure (GritCompress, src/compress.c; docs/compressible.md) ----
grit_test(test_compress)
add_test(NAME compress_1rank COMMAND test_compress)
add_test(NAME compress_2ranks COMMAND ${MPIEXEC_EXECUTABLE} ${MPIEXEC_ARGS} -n 2 $<TARGET_FILE:test_compress>)

# ParaView picture of a small grit run and XDMF block names (tests/test_paraview.py);
# reported as skipped when pvbatch or Xvfb is missing (scripts/setup.sh --paraview)
add_test(NAME paraview_snapshot COMMAND ${CMAKE_COMMAND} -E env GRIT_EXE=$<TARGET_FILE:grit>
         ${Python3_EXECUTABLE} -m pytest -q -rs -p no:cacheprovider ${CMAKE_CURRENT_SOURCE_DIR}/test_paraview.py
         WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
set_tests_properties(paraview_snapshot PROPERTIES SKIP_REGULAR_EXPRESSION "SKIPPED .*pvbatch/Xvfb not found")

# the thesis campaign's driver (runs/thesis/run.sh): every run valid, one tiny run logged and marked done
add_test(NAME thesis_driver COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/thesis_driver.sh $<TARGET_FILE:grit> ${CMAKE_CURRENT_BINARY_DIR}/work/thesis_driver)

get_property(grit_tests DIRECTORY PROPERTY TESTS)
set_tests_properties(${grit_tests} PROPERTIES ENVIRONMENT "OMPI_ALLOW_RUN_AS_ROOT=1;OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1;OMPI_MCA_rmaps_base_oversubscribe=1" TIMEOUT 600)
