if(CMAKE_SCRIPT_MODE_FILE)
  cmake_minimum_required(VERSION 3.20) # script mode: IN_LIST and the other modern policies
endif()
# icepd_layer(NAME DEPENDS <folders...> SOURCES <files...>): the static library icepd_NAME from
# src/NAME/, whose headers are include/icepd/NAME/, linked PUBLIC to the libraries of the folders
# it DEPENDS on (which must be declared before it, so the graph cannot have a cycle).
# icepd_check_layering(): after all folders are declared, scan every file of src/<folder>/ and
# include/icepd/<folder>/ for #include "icepd/<other>/..." and stop the configure on any
# <other> that is neither <folder> nor one of its DEPENDS.
set(ICEPD_LAYERS "" CACHE INTERNAL "")

function(icepd_layer name)
  cmake_parse_arguments(L "" "" "DEPENDS;SOURCES" ${ARGN})
  foreach(dep ${L_DEPENDS})
    if(NOT dep IN_LIST ICEPD_LAYERS)
      message(FATAL_ERROR "icepd: layer '${name}' depends on '${dep}', which is not declared "
                          "before it in src/CMakeLists.txt (layers are declared bottom-up)")
    endif()
  endforeach()
  set(libs)
  foreach(dep ${L_DEPENDS})
    list(APPEND libs icepd_${dep})
  endforeach()
  list(TRANSFORM L_SOURCES PREPEND ${CMAKE_CURRENT_SOURCE_DIR}/)
  if(L_SOURCES)
    add_library(icepd_${name} STATIC ${L_SOURCES})
    target_compile_options(icepd_${name} PRIVATE ${ICEPD_WARNINGS} ${ICEPD_OPT})
    target_link_libraries(icepd_${name} PUBLIC ${libs} icepd_deps)
  else()
    add_library(icepd_${name} INTERFACE)
    target_link_libraries(icepd_${name} INTERFACE ${libs} icepd_deps)
  endif()
  set(ICEPD_LAYERS ${ICEPD_LAYERS} ${name} CACHE INTERNAL "")
  set(ICEPD_LAYER_DEPENDS_${name} ${L_DEPENDS} CACHE INTERNAL "")
endfunction()

# Also run as a script (cmake -DROOT=<source dir> -P src/layering.cmake check) by
# tests/tools/test_layering.py on a scratch tree; it reads the DEPENDS lines of
# src/CMakeLists.txt itself there.
function(icepd_check_layering_in root)
  set(errors "")
  foreach(layer ${ICEPD_LAYERS})
    set(allowed ${layer} ${ICEPD_LAYER_DEPENDS_${layer}})
    file(GLOB_RECURSE files ${root}/src/${layer}/*.cpp ${root}/src/${layer}/*.hpp
                            ${root}/include/icepd/${layer}/*.hpp ${root}/include/icepd/${layer}/*.in)
    foreach(f ${files})
      file(STRINGS ${f} lines REGEX "^[ \t]*#[ \t]*include[ \t]*[\"<]icepd/")
      foreach(line ${lines})
        string(REGEX MATCH "icepd/([a-z_]+)/" _ "${line}")
        set(target "${CMAKE_MATCH_1}")
        if(target STREQUAL "")
          string(APPEND errors "\n  ${f}: '${line}' names no folder (use icepd/<folder>/x.hpp)")
        elseif(NOT target IN_LIST allowed)
          string(REPLACE ";" ", " allowed_text "${allowed}")
          string(APPEND errors "\n  ${f}: '${line}' reaches up or across to '${target}'; "
                               "'${layer}' may include only: ${allowed_text}")
        endif()
      endforeach()
    endforeach()
  endforeach()
  if(errors)
    message(FATAL_ERROR "icepd: wrong-way includes (docs/architecture.md, 'Layers'):${errors}")
  endif()
endfunction()

macro(icepd_check_layering)
  icepd_check_layering_in(${CMAKE_SOURCE_DIR})
endmacro()

if(CMAKE_SCRIPT_MODE_FILE)
  # Script mode: rebuild the layer table from the icepd_layer(...) calls of ROOT/src/CMakeLists.txt.
  file(READ ${ROOT}/src/CMakeLists.txt text)
  string(REGEX MATCHALL "icepd_layer\\([a-z_]+[^)]*\\)" calls "${text}")
  set(ICEPD_LAYERS "")
  foreach(call ${calls})
    string(REGEX MATCH "icepd_layer\\(([a-z_]+)" _ "${call}")
    set(name ${CMAKE_MATCH_1})
    string(REGEX MATCH "DEPENDS([^S]*)SOURCES" _ "${call}")
    string(STRIP "${CMAKE_MATCH_1}" deps)
    string(REGEX REPLACE "[ \t\n]+" ";" deps "${deps}")
    list(APPEND ICEPD_LAYERS ${name})
    set(ICEPD_LAYER_DEPENDS_${name} ${deps})
  endforeach()
  icepd_check_layering_in(${ROOT})
  message(STATUS "icepd: layering ok (${ICEPD_LAYERS})")
endif()
