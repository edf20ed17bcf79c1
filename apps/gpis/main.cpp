// gpis: Gaussian Process Implicit Surfaces and grasp quality under shape uncertainty.

#include <exception>
#include <iostream>
#include <map>

#include "command.h"
#include "gpis/error.h"
#include "gpis/gp/allocator.h"
#include "gpis/gp/atomic_file.h"

namespace gpis::app {
std::vector<Command>& commands() {
  static std::vector<Command> registry;
  return registry;
}
CommandRegistration::CommandRegistration(std::string name, std::string description, Setup setup) {
  commands().push_back({std::move(name), std::move(description), std::move(setup)});
}
}  // namespace gpis::app

int main(int argc, char** argv) {
  using namespace gpis::app;
  gpis::gp::keep_freed_memory_for_reuse();  // large matrices reuse heap memory (gpis/gp/allocator.h)
  // SIGINT/SIGTERM remove any half-written output's temporary file, then end the process.
  gpis::gp::install_interrupt_cleanup();
  CLI::App app{"gpis: Gaussian Process Implicit Surfaces (GPIS) from noisy signed-distance\n"
               "observations, and grasp quality under the shape uncertainty they leave."};
  app.require_subcommand(1);
  std::map<CLI::App*, Action> actions;
  for (auto& command : commands()) {
    CLI::App* sub = app.add_subcommand(command.name, command.description);
    actions[sub] = command.setup(*sub);
  }
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    // One line, the usage exit code of the error contract (docs/errors.md).
    std::string what = e.what();
    for (char& c : what)
      if (c == '\n') c = ' ';
    std::cerr << "gpis: error: " << what << " (see gpis --help)\n";
    return gpis::exit_code(gpis::ErrorCategory::Usage);
  }
  try {
    for (auto& [sub, action] : actions) {
      if (!sub->parsed()) continue;
      // Output targets are checked before any work, so a bad --out does not cost a whole run.
      for (const char* flag : {"--out", "--plot", "--mesh", "--ply"}) {
        const CLI::Option* option = sub->get_option_no_throw(flag);
        if (option != nullptr && option->count() > 0) gpis::gp::check_output_target(option->as<std::string>(), flag);
      }
      return action();
    }
  } catch (const gpis::Error& e) {
    std::cerr << "gpis: error: " << e.what() << "\n";
    return gpis::exit_code(e.category());
  } catch (const std::exception& e) {
    std::cerr << "gpis: internal error: " << e.what() << "\n";
    return 1;
  }
  return 1;
}
