# Code generation of the DDS wire types with fastddsgen (Fast DDS 2.9 / fastddsgen 2.3) at build time.
#
# fastddsgen also emits code for every IDL a file #includes, into that file's output directory; to keep
# one copy of each type, every IDL is generated into its own scratch directory and only its own four
# files are copied to generated/<pkg>/msg/, where the #include "<pkg>/msg/<Name>.h" lines find them.
include_guard(GLOBAL)

find_program(FASTDDSGEN_EXECUTABLE fastddsgen REQUIRED)

# dvslam_fastddsgen(<target> ROOTS <idl include roots...> IDLS <paths relative to a root...>)
# Creates a static library <target> holding the generated types and their PubSubTypes.
function(dvslam_fastddsgen target)
  cmake_parse_arguments(ARG "" "" "ROOTS;IDLS" ${ARGN})
  set(gen_root ${CMAKE_CURRENT_BINARY_DIR}/generated)
  set(scratch_root ${CMAKE_CURRENT_BINARY_DIR}/fastddsgen_scratch)
  set(include_flags)
  foreach(root IN LISTS ARG_ROOTS)
    list(APPEND include_flags -I ${root})
  endforeach()
  set(all_sources)
  set(all_idl_files)
  foreach(rel IN LISTS ARG_IDLS)
    set(idl_abs "")
    foreach(root IN LISTS ARG_ROOTS)
      if(EXISTS ${root}/${rel})
        set(idl_abs ${root}/${rel})
        set(idl_root ${root})
      endif()
    endforeach()
    if(NOT idl_abs)
      message(FATAL_ERROR "dvslam_fastddsgen: ${rel} not found under ${ARG_ROOTS}")
    endif()
    list(APPEND all_idl_files ${idl_abs})
    get_filename_component(rel_dir ${rel} DIRECTORY)
    get_filename_component(stem ${rel} NAME_WE)
    string(MAKE_C_IDENTIFIER ${rel} scratch_name)
    set(scratch ${scratch_root}/${scratch_name})
    set(out_dir ${gen_root}/${rel_dir})
    set(outs ${out_dir}/${stem}.h ${out_dir}/${stem}.cxx
             ${out_dir}/${stem}PubSubTypes.h ${out_dir}/${stem}PubSubTypes.cxx)
    add_custom_command(
      OUTPUT ${outs}
      COMMAND ${CMAKE_COMMAND} -E rm -rf ${scratch}
      COMMAND ${CMAKE_COMMAND} -E make_directory ${scratch} ${out_dir}
      COMMAND ${FASTDDSGEN_EXECUTABLE} -cs -replace -d ${scratch} ${include_flags} ${idl_abs} > ${scratch}.log
      COMMAND ${CMAKE_COMMAND} -E copy_if_different
              ${scratch}/${stem}.h ${scratch}/${stem}.cxx
              ${scratch}/${stem}PubSubTypes.h ${scratch}/${stem}PubSubTypes.cxx ${out_dir}
      DEPENDS ${idl_abs}
      WORKING_DIRECTORY ${idl_root}
      COMMENT "fastddsgen ${rel}"
      VERBATIM)
    list(APPEND all_sources ${outs})
  endforeach()
  add_library(${target} STATIC ${all_sources})
  target_include_directories(${target} SYSTEM PUBLIC ${gen_root})
  target_link_libraries(${target} PUBLIC fastrtps fastcdr PRIVATE dvslam_generated_options)
  target_compile_features(${target} PUBLIC cxx_std_20)
  set_target_properties(${target} PROPERTIES POSITION_INDEPENDENT_CODE ON)
  # Re-run generation when any IDL (including ones pulled in by #include) changes.
  set_property(TARGET ${target} PROPERTY DVSLAM_IDL_FILES ${all_idl_files})
endfunction()
