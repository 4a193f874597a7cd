# dvslam_embed_text(<out.cpp> <namespace> <symbol> <file>): a C++ source defining
#   namespace <namespace> { extern const char* const <symbol>; }  holding the text of <file>,
# regenerated (at configure time) when the file changes. Used for built-in defaults (QoS profiles)
# so that binaries work from any directory.
include_guard(GLOBAL)

function(dvslam_embed_text out ns symbol file)
  file(READ ${file} content)
  set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${file})
  set(text "// Generated from ${file} by dvslam_embed_text; do not edit.\nnamespace ${ns} {\nextern const char* const ${symbol};\nconst char* const ${symbol} = R\"DVSLAM_EMBED(${content})DVSLAM_EMBED\";\n}  // namespace ${ns}\n")
  file(CONFIGURE OUTPUT ${out} CONTENT "${text}" @ONLY)
endfunction()
