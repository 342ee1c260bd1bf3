# The MPI engine of partitioned builds (build --mpi; voxdag/mpi_build.hpp). Included by the top
# CMakeLists.txt when VOXDAG_MPI is on and MPI is found.
target_sources(voxdag PRIVATE src/mpi/mpi_build.cpp)
target_link_libraries(voxdag PUBLIC MPI::MPI_CXX)
target_compile_definitions(voxdag PUBLIC VOXDAG_HAVE_MPI=1)
