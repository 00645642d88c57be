find_package(Protobuf REQUIRED)

protobuf_generate_cpp(MOCAP_PROTO_SRCS MOCAP_PROTO_HDRS mocap.proto session.proto)

mocap_add_library(mocap_proto
  SOURCES ${MOCAP_PROTO_SRCS}
  PUBLIC_LINKS protobuf::libprotobuf)
# Generated code: our warning flags are not its business.
target_compile_options(mocap_proto PRIVATE -w)
target_include_directories(mocap_proto PUBLIC ${CMAKE_CURRENT_BINARY_DIR})
