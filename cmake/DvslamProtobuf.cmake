# Protobuf code generation for persisted files (checkpoints, map, place database): idl/proto/*.proto.
include_guard(GLOBAL)

# dvslam_protobuf(<target> PROTOS <files...>): a static library with the generated messages.
function(dvslam_protobuf target)
  cmake_parse_arguments(ARG "" "" "PROTOS" ${ARGN})
  set(out_dir ${CMAKE_CURRENT_BINARY_DIR}/proto_gen)
  file(MAKE_DIRECTORY ${out_dir})
  set(srcs)
  foreach(proto IN LISTS ARG_PROTOS)
    get_filename_component(abs ${proto} ABSOLUTE)
    get_filename_component(dir ${abs} DIRECTORY)
    get_filename_component(stem ${abs} NAME_WE)
    set(outs ${out_dir}/${stem}.pb.cc ${out_dir}/${stem}.pb.h)
    add_custom_command(
      OUTPUT ${outs}
      COMMAND protobuf::protoc --cpp_out=${out_dir} -I ${dir} ${abs}
      DEPENDS ${abs} protobuf::protoc
      COMMENT "protoc ${stem}.proto"
      VERBATIM)
    list(APPEND srcs ${outs})
  endforeach()
  add_library(${target} STATIC ${srcs})
  target_include_directories(${target} SYSTEM PUBLIC ${out_dir})
  target_link_libraries(${target} PUBLIC protobuf::libprotobuf PRIVATE dvslam_generated_options)
  set_target_properties(${target} PROPERTIES POSITION_INDEPENDENT_CODE ON)
endfunction()
