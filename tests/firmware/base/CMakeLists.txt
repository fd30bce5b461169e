# The framework (firmware/base): Result and Status, the fixed containers, the rings and slots, fw::ErrorText;
# also hal::TofFrame's reserved planes (a header of hal, used through the same containers).
backreach_test(test_base SOURCES test_base.cpp LIBS fw_base)
