# fw_record: the recording format (FORMAT.md), the recorder and the black box fed from the I/O side, and
# deterministic replay through the pipeline.
find_package(Threads REQUIRED)
add_library(fw_record STATIC codec.cpp writer.cpp reader.cpp frame_slot.cpp recorder.cpp black_box.cpp replay.cpp)
target_link_libraries(fw_record PUBLIC fw_flags fw_base fw_io hal rt_pipeline rt_physics drivers_posix ZLIB::ZLIB PkgConfig::ZSTD Threads::Threads)
