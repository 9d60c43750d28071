cmake_minimum_required(VERSION 3.0.2)
project(serocs)

# Nothing is built here: the node is the `serocs` binary (cargo build --release in the
# serocs repository, or `cargo install --path bridge`). The package installs its launch file,
# the example parameters and the wrapper that roslaunch executes (roslaunch only starts
# executables it finds inside a package).
find_package(catkin REQUIRED)
catkin_package()

install(DIRECTORY launch config
  DESTINATION ${CATKIN_PACKAGE_SHARE_DESTINATION})
install(PROGRAMS scripts/serocs_node
  DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION})
