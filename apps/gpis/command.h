#pragma once
// Subcommands of `gpis` register themselves here, so a new command is one new
// file apps/gpis/cmd_<name>.cpp and nothing else:
//
//   static gpis::app::CommandRegistration reg{"fit", "Fit a GPIS to observations",
//       [](CLI::App& sub) { /* add options */ return [=]() -> int { /* run */ return 0; }; }};
//
// The setup function adds the command's options to `sub` and returns the action
// to run when the command was chosen. Actions throw gpis::Error for anything the
// user did wrong; main() prints it on one line and exits with its category's code.
#include <CLI/CLI.hpp>
#include <Eigen/Core>
#include <functional>
#include <string>
#include <vector>

namespace gpis::app {

using Action = std::function<int()>;
using Setup = std::function<Action(CLI::App&)>;

struct CommandRegistration {
  CommandRegistration(std::string name, std::string description, Setup setup);
};

struct Command {
  std::string name, description;
  Setup setup;
};
std::vector<Command>& commands();

// A vector's entries as a std::vector (what nlohmann::json writes as an array).
inline std::vector<double> to_std(const Eigen::VectorXd& v) { return {v.data(), v.data() + v.size()}; }

}  // namespace gpis::app
