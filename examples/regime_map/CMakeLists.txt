granular_add_program(granular-regime-map main.cpp)
