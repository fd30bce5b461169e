# The simulated ToF camera (drivers/sim): its scene, noise, pacing and zero-allocation contract.
backreach_test(test_sim_tof SOURCES test_sim_tof.cpp LIBS drivers_sim drivers_posix test_alloc_counter)
