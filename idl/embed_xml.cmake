# cmake -DIN=casrl_qos.xml -DOUT=qos_profiles.cpp -P embed_xml.cmake
file(READ "${IN}" xml)
file(WRITE "${OUT}" "// Generated from casrl_qos.xml by embed_xml.cmake; do not edit.\n"
  "namespace casrl::wire { extern const char* const kQosProfilesXml;\n"
  "const char* const kQosProfilesXml = R\"casrl_xml(${xml})casrl_xml\"; }\n")
