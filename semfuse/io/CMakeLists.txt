semfuse_add_module(io
  SOURCES file_util.cpp columns.cpp kitti.cpp ply.cpp pcd.cpp image_io.cpp ouster.cpp npz.cpp sequence.cpp kitti_export.cpp
    torch_pickle.cpp mcap.cpp ros_msgs.cpp bag_sequence.cpp ros_bag_writer.cpp bag_file.cpp ros1_bag.cpp decompress.cpp
  PUBLIC_DEPS semfuse::core semfuse::geometry opencv_core
  PRIVATE_DEPS opencv_imgcodecs opencv_imgproc nlohmann_json::nlohmann_json PkgConfig::PCAP ZLIB::ZLIB PkgConfig::ZSTD PkgConfig::LZ4 PkgConfig::DEFLATE BZip2::BZip2 yaml-cpp)
