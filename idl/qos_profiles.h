#pragma once
// casrl_qos.xml as embedded at build time (idl/embed_xml.cmake).
namespace casrl::wire {
extern const char* const kQosProfilesXml;
}
