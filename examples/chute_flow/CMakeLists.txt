granular_add_program(granular-chute main.cpp)
