# The file formats (firmware/io): PGM, PNG, PCD (LZF included), depth images.
backreach_test(test_io SOURCES test_io.cpp LIBS fw_io)
