# A tiny downstream project: proves `cmake --install` exports usable targets, and that the
# embedding calls a planner needs are public (tests/consumer/main.cpp).
cmake_minimum_required(VERSION 3.22)
project(gpis_consumer LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 17)
find_package(gpis REQUIRED)
add_executable(consumer main.cpp)
target_link_libraries(consumer PRIVATE gpis::grasp gpis::gp gpis::solvers)
