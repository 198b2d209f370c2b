granular_add_program(granular-theory-comparison main.cpp)
