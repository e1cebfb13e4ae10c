#pragma once
// The fleet's Prometheus metrics, defined once (names, help texts, labels; histograms from
// common/metrics/histograms.h): a FleetSnapshot described into a metrics::Exposition. `casrl monitor
// --prometheus` describes everything it observes; each process's --metrics endpoint describes a snapshot holding
// only its own newest stats sample, so both expose the same names, types and help texts by construction.
#include "metrics/exposition.h"
#include "transport/monitor.h"

namespace casrl::transport {

void describe_fleet(const FleetSnapshot& s, metrics::Exposition& out);

}  // namespace casrl::transport
