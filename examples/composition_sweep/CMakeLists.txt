granular_add_program(granular-composition-sweep main.cpp)
