# The installer's calibration library (firmware/calib): layout, fingertip, stillness, fit, procedure.
backreach_test(test_calib SOURCES test_calib.cpp LIBS fw_calib)
