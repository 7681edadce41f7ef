# A project outside rbcflow that builds against an installed rbcflow:
#   cmake -S . -B build -DCMAKE_PREFIX_PATH=<prefix> && cmake --build build && build/rbcflow_consumer <cell case> <plasma case>
cmake_minimum_required(VERSION 3.22)
project(rbcflow_consumer LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)

find_package(rbcflow 0.2 REQUIRED)
message(STATUS "consumer: rbcflow ${rbcflow_VERSION} from ${rbcflow_DIR} (IB reference: ${rbcflow_HAVE_IB})")

add_executable(rbcflow_consumer main.cpp)
target_link_libraries(rbcflow_consumer PRIVATE rbcflow::sph rbcflow::cases rbcflow::membrane)
