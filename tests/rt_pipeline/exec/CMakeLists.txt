# The executive (rt_pipeline/exec) on a ManualClock: stages, deadlines, the stall blamed on its stage.
backreach_test(test_executive SOURCES test_executive.cpp LIBS rt_exec drivers_posix)
