# Deployment: support library and tools (deploy/CMakeLists.txt), install rules for the
# executables, configuration, DDS profiles, security script and systemd units, and CPack
# Debian packages, one per component:
#   safescad-common    DDS profiles, shared settings, security script, operator tools, the
#                      shipped controller tables and problem spec (plan, adapt and synth read them)
#   safescad-monitor, -analyse, -plan, -execute   one stage each, with its config and unit
#   safescad-adapt     the optional adaptation process, its config and unit; installed but
#                      not enabled (it needs the operator's table signing key, docs/deploy.md)
#   safescad-synth     the offline synthesiser (if built)
# Configuration and units go to absolute paths (/etc/safescad, /lib/systemd/system), so a
# staging install is `DESTDIR=/tmp/stage cmake --install build`; packages: `cpack -G DEB`
# in the build directory (docs/deploy.md). Included at the end of the top-level CMakeLists.txt.
add_subdirectory(${CMAKE_CURRENT_LIST_DIR} ${CMAKE_BINARY_DIR}/deploy)
if(NOT TARGET safescad_deploy_support)
  return()  # deploy/CMakeLists.txt said why
endif()

# The units name /usr/bin/...: install there unless told otherwise (-DCMAKE_INSTALL_PREFIX=...,
# then also -DSAFESCAD_PACKAGE_PREFIX=... so the units point at the right place).
if(CMAKE_INSTALL_PREFIX_INITIALIZED_TO_DEFAULT)
  set(CMAKE_INSTALL_PREFIX "/usr" CACHE PATH "install prefix" FORCE)
endif()
set(SAFESCAD_ETC_DIR "/etc/safescad" CACHE PATH "where the packages put configuration")
set(SAFESCAD_UNIT_DIR "/lib/systemd/system" CACHE PATH "where the packages put systemd units")
set(SAFESCAD_PACKAGE_PREFIX "/usr" CACHE PATH "install prefix of the Debian packages")
set(SAFESCAD_BIN_DIR "${SAFESCAD_PACKAGE_PREFIX}/bin")
set(SAFESCAD_DATA_DIR "${SAFESCAD_PACKAGE_PREFIX}/share/safescad")
set(_d ${CMAKE_CURRENT_LIST_DIR})

# The installed analyse.toml names the dnn model and regions by their installed paths (the
# relative paths of deploy/config/analyse.toml only resolve in a source tree).
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${_d}/config/analyse.toml)
file(READ ${_d}/config/analyse.toml _analyse_toml)
string(REPLACE "model = \"models/" "model = \"${SAFESCAD_DATA_DIR}/models/" _analyse_toml "${_analyse_toml}")
string(REPLACE "regions = \"models/" "regions = \"${SAFESCAD_DATA_DIR}/models/" _analyse_toml "${_analyse_toml}")
file(WRITE ${CMAKE_BINARY_DIR}/deploy/config/analyse.toml "${_analyse_toml}")
# Likewise adapt.toml: the installed spec, the installed default table, the state file in the
# unit's StateDirectory; table_private_key stays empty for the operator (docs/deploy.md).
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${_d}/config/adapt.toml)
file(READ ${_d}/config/adapt.toml _adapt_toml)
foreach(_kv "spec_file=${SAFESCAD_DATA_DIR}/spec/default-instance.toml"
            "table_file=${SAFESCAD_DATA_DIR}/controllers/default.json"
            "state_file=/var/lib/safescad/adapt.state.json")
  string(REPLACE "=" ";" _kv "${_kv}")
  list(GET _kv 0 _k)
  list(GET _kv 1 _v)
  string(FIND "${_adapt_toml}" "\n${_k} = \"\"\n" _at)
  if(_at EQUAL -1)
    message(FATAL_ERROR "deploy/config/adapt.toml: no line '${_k} = \"\"' to fill in with the installed path")
  endif()
  string(REPLACE "\n${_k} = \"\"\n" "\n${_k} = \"${_v}\"\n" _adapt_toml "${_adapt_toml}")
endforeach()
file(WRITE ${CMAKE_BINARY_DIR}/deploy/config/adapt.toml "${_adapt_toml}")
foreach(stage monitor analyse plan execute)
  install(TARGETS safescad-${stage} RUNTIME DESTINATION bin COMPONENT ${stage})
  if(stage STREQUAL "analyse")
    install(FILES ${CMAKE_BINARY_DIR}/deploy/config/analyse.toml DESTINATION ${SAFESCAD_ETC_DIR} COMPONENT analyse)
  else()
    install(FILES ${_d}/config/${stage}.toml DESTINATION ${SAFESCAD_ETC_DIR} COMPONENT ${stage})
  endif()
  configure_file(${_d}/systemd/safescad-${stage}.service.in ${CMAKE_BINARY_DIR}/deploy/safescad-${stage}.service @ONLY)
  install(FILES ${CMAKE_BINARY_DIR}/deploy/safescad-${stage}.service DESTINATION ${SAFESCAD_UNIT_DIR} COMPONENT ${stage})
  # Maintainer scripts: enable and (re)start the service on install, stop it on removal.
  foreach(script postinst prerm postrm)
    set(SAFESCAD_STAGE ${stage})
    configure_file(${_d}/systemd/${script}.in ${CMAKE_BINARY_DIR}/deploy/${stage}/${script} @ONLY)
  endforeach()
  file(WRITE ${CMAKE_BINARY_DIR}/deploy/${stage}/conffiles "${SAFESCAD_ETC_DIR}/${stage}.toml\n")
  string(TOUPPER ${stage} _S)
  set(CPACK_DEBIAN_${_S}_PACKAGE_CONTROL_EXTRA
      "${CMAKE_BINARY_DIR}/deploy/${stage}/postinst;${CMAKE_BINARY_DIR}/deploy/${stage}/prerm;${CMAKE_BINARY_DIR}/deploy/${stage}/postrm;${CMAKE_BINARY_DIR}/deploy/${stage}/conffiles")
  set(CPACK_COMPONENT_${_S}_DEPENDS common)
  set(CPACK_COMPONENT_${_S}_DESCRIPTION "Safe-SCAD ${stage} stage: executable, configuration and systemd service")
endforeach()
# Every shipped controller table: the knee default and the front members of docs/validation.md.
# In common: the planner starts from them and so does safescad-adapt (its table_file).
file(GLOB _controllers ${_d}/controllers/*.json)
install(FILES ${_controllers} DESTINATION share/safescad/controllers COMPONENT common)
# The shipped problem spec: safescad-adapt's prior and model (spec_file) and the synthesiser's
# default instance; one package owns the path, the others depend on it.
install(FILES ${_d}/spec/default-instance.toml DESTINATION share/safescad/spec COMPONENT common)
# Every shipped model with its regions and build report (the default takeover-v3 with its
# per-driver baseline, the earlier takeover-v2 and the robustly trained takeover-v2-ibp, docs/dnn.md).
file(GLOB _models ${_d}/models/*.json)
install(FILES ${_models} DESTINATION share/safescad/models COMPONENT analyse)

install(TARGETS safescad-up safescad-table safescad-sign safescad-dds-config RUNTIME DESTINATION bin COMPONENT common)
install(FILES ${_d}/cyclonedds/loopback.xml ${_d}/cyclonedds/multihost.xml ${_d}/cyclonedds/secure.xml
        DESTINATION ${SAFESCAD_ETC_DIR}/cyclonedds COMPONENT common)
install(FILES ${_d}/systemd/safescad.env DESTINATION ${SAFESCAD_ETC_DIR} COMPONENT common)
install(PROGRAMS ${_d}/security/make-security.sh DESTINATION share/safescad/security COMPONENT common)
install(FILES ${_d}/README.md DESTINATION share/doc/safescad-common COMPONENT common)
file(WRITE ${CMAKE_BINARY_DIR}/deploy/common/conffiles
     "${SAFESCAD_ETC_DIR}/safescad.env\n${SAFESCAD_ETC_DIR}/cyclonedds/loopback.xml\n${SAFESCAD_ETC_DIR}/cyclonedds/multihost.xml\n${SAFESCAD_ETC_DIR}/cyclonedds/secure.xml\n")
set(CPACK_DEBIAN_COMMON_PACKAGE_CONTROL_EXTRA "${CMAKE_BINARY_DIR}/deploy/common/conffiles")
set(CPACK_COMPONENT_COMMON_DESCRIPTION "Safe-SCAD shared files: Cyclone DDS profiles, settings, security script, operator tools")
set(_components common monitor analyse plan execute)
# The optional fifth process: packaged like a stage, but its postinst only reloads systemd and
# says how to enable it (postinst-adapt.in); prerm/postrm are the stages' (stop, disable, reload).
if(TARGET safescad-adapt)
  install(TARGETS safescad-adapt RUNTIME DESTINATION bin COMPONENT adapt)
  install(FILES ${CMAKE_BINARY_DIR}/deploy/config/adapt.toml DESTINATION ${SAFESCAD_ETC_DIR} COMPONENT adapt)
  configure_file(${_d}/systemd/safescad-adapt.service.in ${CMAKE_BINARY_DIR}/deploy/safescad-adapt.service @ONLY)
  install(FILES ${CMAKE_BINARY_DIR}/deploy/safescad-adapt.service DESTINATION ${SAFESCAD_UNIT_DIR} COMPONENT adapt)
  set(SAFESCAD_STAGE adapt)
  configure_file(${_d}/systemd/postinst-adapt.in ${CMAKE_BINARY_DIR}/deploy/adapt/postinst @ONLY)
  foreach(script prerm postrm)
    configure_file(${_d}/systemd/${script}.in ${CMAKE_BINARY_DIR}/deploy/adapt/${script} @ONLY)
  endforeach()
  file(WRITE ${CMAKE_BINARY_DIR}/deploy/adapt/conffiles "${SAFESCAD_ETC_DIR}/adapt.toml\n")
  set(CPACK_DEBIAN_ADAPT_PACKAGE_CONTROL_EXTRA
      "${CMAKE_BINARY_DIR}/deploy/adapt/postinst;${CMAKE_BINARY_DIR}/deploy/adapt/prerm;${CMAKE_BINARY_DIR}/deploy/adapt/postrm;${CMAKE_BINARY_DIR}/deploy/adapt/conffiles")
  set(CPACK_COMPONENT_ADAPT_DEPENDS common)
  set(CPACK_COMPONENT_ADAPT_DESCRIPTION "Safe-SCAD personalised adaptation (optional): executable, configuration and systemd service, not enabled on install")
  list(APPEND _components adapt)
endif()
if(TARGET safescad-synth)
  install(TARGETS safescad-synth RUNTIME DESTINATION bin COMPONENT synth)
  set(CPACK_COMPONENT_SYNTH_DEPENDS common)  # the default spec
  set(CPACK_COMPONENT_SYNTH_DESCRIPTION "Safe-SCAD offline controller synthesiser")
  list(APPEND _components synth)
endif()

set(CPACK_GENERATOR DEB)
set(CPACK_PACKAGE_NAME safescad)
set(CPACK_PACKAGE_VENDOR "Safe-SCAD")
set(CPACK_PACKAGE_CONTACT "Safe-SCAD team <safescad@localhost>")
set(CPACK_PACKAGE_VERSION ${PROJECT_VERSION})
set(CPACK_PACKAGE_DESCRIPTION_SUMMARY "Safe-SCAD driver-attentiveness manager (MAPE loop over Cyclone DDS)")
set(CPACK_PACKAGING_INSTALL_PREFIX ${SAFESCAD_PACKAGE_PREFIX})
set(CPACK_COMPONENTS_ALL ${_components})
set(CPACK_DEB_COMPONENT_INSTALL ON)
set(CPACK_DEBIAN_FILE_NAME DEB-DEFAULT)
set(CPACK_DEBIAN_PACKAGE_SHLIBDEPS ON)
set(CPACK_DEBIAN_ENABLE_COMPONENT_DEPENDS ON)
set(CPACK_DEBIAN_PACKAGE_SECTION misc)
set(CPACK_DEBIAN_COMMON_PACKAGE_DEPENDS "openssl")
include(CPack)
