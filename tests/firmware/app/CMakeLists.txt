# The kiosk application (firmware/app): the black box's plan, and the application on a display that fails
# (render status counted, health unhealthy).
backreach_test(test_blackbox_plan SOURCES test_blackbox_plan.cpp LIBS fw_app)
if(TARGET render)
  backreach_test(test_app_display SOURCES test_app_display.cpp LIBS fw_app drivers_sim drivers_posix render)
endif()
