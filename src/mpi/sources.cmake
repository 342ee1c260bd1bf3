# The MPI engine of partitioned builds (build --mpi; voxdag/mpi_build.hpp), in voxdag::build.
# Included by the top CMakeLists.txt when VOXDAG_MPI is on and MPI is found.
target_sources(voxdag_build PRIVATE src/mpi/mpi_build.cpp src/mpi/mpi_ranges.cpp)
target_link_libraries(voxdag_build PUBLIC MPI::MPI_CXX)
target_compile_definitions(voxdag_build PUBLIC VOXDAG_HAVE_MPI=1)
