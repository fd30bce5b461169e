# One allocation counter for the zero-allocation tests (alloc_counter.hpp). An OBJECT library: its object,
# which replaces the global operator new and defines the __wrap_ allocators, goes into every test that links
# it (a static archive member nobody references by name could be dropped). The --wrap link options come with
# it (free is wrapped too, for the bytes held). A test links it and does not replace operator new or wrap
# malloc itself.
add_library(test_alloc_counter OBJECT alloc_counter.cpp)
target_link_libraries(test_alloc_counter PRIVATE fw_flags)
target_include_directories(test_alloc_counter INTERFACE ${CMAKE_SOURCE_DIR})
target_link_options(test_alloc_counter INTERFACE -Wl,--wrap=malloc -Wl,--wrap=calloc -Wl,--wrap=realloc -Wl,--wrap=free)

# The same counter for the whole process (test_alloc_counter_process): the same source compiled to replace
# malloc, calloc, realloc, free and the aligned allocators themselves, so that allocations made inside shared
# libraries count too; operator new stays libstdc++'s (it goes through malloc). No --wrap. A test links one
# of the two, never both, and defines no allocator itself.
add_library(test_alloc_counter_process OBJECT alloc_counter.cpp)
target_compile_definitions(test_alloc_counter_process PRIVATE ALLOC_COUNTER_WHOLE_PROCESS)
target_link_libraries(test_alloc_counter_process PRIVATE fw_flags)
target_include_directories(test_alloc_counter_process INTERFACE ${CMAKE_SOURCE_DIR})

# The whole-process counter with the executable's own calls told apart (test_alloc_counter_own): the
# executable's objects are linked with --wrap=malloc/calloc/realloc (its own calls), malloc and friends are
# replaced for the whole process (every call), operator new counts as own when called from the executable.
add_library(test_alloc_counter_own OBJECT alloc_counter.cpp)
target_compile_definitions(test_alloc_counter_own PRIVATE ALLOC_COUNTER_WHOLE_PROCESS ALLOC_COUNTER_OWN)
target_link_libraries(test_alloc_counter_own PRIVATE fw_flags)
target_include_directories(test_alloc_counter_own INTERFACE ${CMAKE_SOURCE_DIR})
target_link_options(test_alloc_counter_own INTERFACE -Wl,--wrap=malloc -Wl,--wrap=calloc -Wl,--wrap=realloc)
