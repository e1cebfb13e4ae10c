#include "commands.h"

namespace casrl::cli {

// `casrl nn ...` arrives with the spiking-network issue.
void add_nn_command(CLI::App& app) { (void)app; }

}  // namespace casrl::cli
