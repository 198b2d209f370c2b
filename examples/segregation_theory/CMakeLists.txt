# examples/segregation_theory: predicted vs measured segregation index (paper section 5, figure 7)
granular_add_program(segregation_theory main.cpp)
target_compile_definitions(segregation_theory PRIVATE
  GRANULAR_KT_PLOT_SCRIPT="${PROJECT_SOURCE_DIR}/scripts/plot_segregation.py")

if(GRANULAR_BUILD_TESTS)
  # Write a synthetic fields CSV with the example itself, then run the prediction on it.
  set(_kt_dir ${CMAKE_CURRENT_BINARY_DIR}/ctest)
  add_test(NAME segregation_theory_write_synthetic
           COMMAND segregation_theory --write-synthetic ${_kt_dir}/synthetic_fields.csv)
  set_tests_properties(segregation_theory_write_synthetic PROPERTIES FIXTURES_SETUP kt_synthetic TIMEOUT 60)
  add_test(NAME segregation_theory_synthetic
           COMMAND segregation_theory --input ${_kt_dir}/synthetic_fields.csv --output ${_kt_dir}/out
                   --r-small 0.425 --r-large 0.575 --no-plot)
  # the synthetic X was made with w0 = 1.1: the conservation must recover it
  set_tests_properties(segregation_theory_synthetic PROPERTIES FIXTURES_REQUIRED kt_synthetic TIMEOUT 60
                       PASS_REGULAR_EXPRESSION "w0 = 1\\.1000000[0-9] \\(conservation")
endif()
