// furrow: one program, many subcommands (see ARCHITECTURE.md, the command-line contract).

#include <cstdio>
#include <fstream>
#include <string>
#include <sys/resource.h>

#include "commands.h"

namespace furrow::cli {

int fail(const std::string& message) {
  std::string one_line = message;
  for (char& c : one_line)
    if (c == '\n' || c == '\r') c = ' ';
  std::fprintf(stderr, "furrow: error: %s\n", one_line.c_str());
  return 1;
}
int fail(const Error& error) { return fail(error.message); }

void print_json(const nlohmann::json& j) { std::printf("%s\n", j.dump(2).c_str()); }

std::uint64_t peak_rss_bytes() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return static_cast<std::uint64_t>(u.ru_maxrss) * 1024;  // ru_maxrss is in KiB on Linux
}

namespace {

// CLI11 reads "-1" into an unsigned option as 2^64 - 1 (a seed of -1 was taken, a count of -1
// asked for 18 quintillion): every unsigned option of every command refuses a minus sign.
void refuse_negative_counts(CLI::App& app) {
  for (CLI::Option* opt : app.get_options()) {
    if (!opt->get_type_name().starts_with("UINT")) continue;
    opt->check(CLI::Validator(
        [](std::string& v) {
          const auto at = v.find_first_not_of(" \t");
          return at != std::string::npos && v[at] == '-' ? std::string("must be a whole number, not negative, got ") + v : std::string();
        },
        ""));
  }
  for (CLI::App* sub : app.get_subcommands([](CLI::App*) { return true; })) refuse_negative_counts(*sub);
}

}  // namespace
}  // namespace furrow::cli

int main(int argc, char** argv) {
  using namespace furrow::cli;
  CLI::App app{"furrow: very large terrains that vehicles deform", "furrow"};
  app.require_subcommand(1);
  app.set_version_flag("--version", "furrow 0.1.0");
  Outcome outcome;
  add_db_commands(app, outcome);
  add_height_command(app, outcome);
  add_fly_command(app, outcome);
  add_stitch_command(app, outcome);
  add_drive_command(app, outcome);
  add_wheel_command(app, outcome);
  add_dust_command(app, outcome);
  add_ship_command(app, outcome);
  add_demo_command(app, outcome);
  refuse_negative_counts(app);
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForVersion& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    std::fprintf(stderr, "furrow: usage error: %s (see furrow --help)\n", e.what());
    return 2;
  } catch (const std::exception& e) {
    // Nothing below throws on bad data; this is a last guard against a crash with no message.
    std::fprintf(stderr, "furrow: error: %s\n", e.what());
    return 1;
  }
  return outcome.exit_code;
}
