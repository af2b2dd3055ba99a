# Unit tests of the simulated world, renderer, plant and person.
scooter_add_gtest(sim_world_test SOURCES world_test.cpp LIBS scooter::sim)
scooter_add_gtest(sim_renderer_test SOURCES renderer_test.cpp LIBS scooter::sim opencv_calib3d)
scooter_add_gtest(sim_plant_test SOURCES plant_test.cpp LIBS scooter::sim)
scooter_add_gtest(sim_person_test SOURCES person_test.cpp LIBS scooter::sim)
scooter_add_gtest(sim_mock_ecu_test SOURCES mock_ecu_test.cpp LIBS scooter::sim)
scooter_add_gtest(sim_realtime_test SOURCES realtime_test.cpp alloc_counter.cpp LIBS scooter::sim)
scooter_add_gtest(sim_serve_test SOURCES serve_test.cpp alloc_counter.cpp LIBS scooter::sim_runner)
scooter_add_gtest(sim_fault_schedule_test SOURCES fault_schedule_test.cpp LIBS scooter::sim)
