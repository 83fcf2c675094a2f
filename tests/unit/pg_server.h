#pragma once
// A private PostgreSQL server for the tests that need one: initdb into a temporary folder,
// pg_ctl start listening only on a Unix socket in that folder, one database "furrow". As root
// (PostgreSQL refuses to run as root) the server runs as the postgres user through runuser. A
// watchdog process stops the server and removes the folder when the test process ends, however
// it ends (its pipe closes when the process dies). Tests that need the server fail, not skip,
// when it cannot start: PgServer::get() reports why.
//
// The server's binaries: $FURROW_PG_BIN, else the newest /usr/lib/postgresql/*/bin.

#include <gtest/gtest.h>
#include <fcntl.h>
#include <pwd.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

namespace furrow::test {

class PgServer {
 public:
  // The process's server, started on first use; ok() false with why() when it could not start.
  static PgServer& get() {
    static PgServer server;
    return server;
  }
  bool ok() const { return ok_; }
  const std::string& why() const { return why_; }
  const std::filesystem::path& dir() const { return dir_; }
  // postgresql:///furrow?host=<socket dir>&user=postgres&world=<world>
  static constexpr const char* kPasswordRole = "furrow_pw";
  static constexpr const char* kPassword = "right-password";
  std::string url(const std::string& world, const std::string& db = "furrow") const {
    return "postgresql:///" + db + "?host=" + dir_.string() + "&user=postgres&world=" + world;
  }
  // Runs the SQL in `file` on database furrow as the server's superuser (psql, stopping at the
  // first error); true on success. For tests that change rows behind furrow's back.
  bool run_sql(const std::filesystem::path& file) const {
    return run(psql_ + " -X -q -v ON_ERROR_STOP=1 -h " + dir_.string() + " -U postgres -d furrow < " + file.string());
  }
  // Runs pg_ctl with the given action (restart, stop, start) and its flags; true on success.
  bool ctl(const std::string& action) const {
    return run(pg_ctl_ + " -D " + (dir_ / "data").string() + " -l " + (dir_ / "log").string() + " -o \"" + options_ + "\" -w " +
               action);
  }

 private:
  PgServer() { ok_ = start(); }

  std::string as_server_user(const std::string& cmd) const {
    return ::geteuid() == 0 ? "runuser -u postgres -- " + cmd : cmd;
  }
  bool run(const std::string& cmd) const {
    const std::string full = as_server_user(cmd) + " >>" + (dir_ / "setup.log").string() + " 2>&1";
    return std::system(full.c_str()) == 0;
  }

  bool start() {
    std::filesystem::path bin;
    if (const char* e = std::getenv("FURROW_PG_BIN")) bin = e;
    else {
      std::error_code ec;
      for (const auto& d : std::filesystem::directory_iterator("/usr/lib/postgresql", ec))
        if (std::filesystem::exists(d.path() / "bin" / "initdb") && (bin.empty() || d.path() / "bin" > bin)) bin = d.path() / "bin";
    }
    if (bin.empty() || !std::filesystem::exists(bin / "initdb")) {
      why_ = "no PostgreSQL server binaries (install postgresql-15, or set FURROW_PG_BIN)";
      return false;
    }
    char tmpl[] = "/tmp/furrow-pg-XXXXXX";
    if (!::mkdtemp(tmpl)) {
      why_ = "cannot create a temporary folder";
      return false;
    }
    dir_ = tmpl;
    if (::geteuid() == 0) {
      const passwd* pw = ::getpwnam("postgres");
      if (!pw || ::chown(tmpl, pw->pw_uid, pw->pw_gid) != 0) {
        why_ = "running as root, but there is no postgres user to run the server as";
        return false;
      }
    }
    pg_ctl_ = (bin / "pg_ctl").string();
    psql_ = (bin / "psql").string();
    options_ = "-k " + dir_.string() + " -c listen_addresses='' -c fsync=off -c max_connections=64";
    if (!run((bin / "initdb").string() + " -D " + (dir_ / "data").string() + " -A trust -U postgres --no-sync -E UTF8")) {
      why_ = "initdb failed (" + (dir_ / "setup.log").string() + ")";
      return false;
    }
    {
      // One role that must give its password (kPasswordRole, kPassword: the wrong-credentials
      // tests), every other connection trusted. The first matching line of pg_hba.conf wins.
      const std::filesystem::path hba = dir_ / "data" / "pg_hba.conf";
      std::ostringstream rest;
      rest << std::ifstream(hba).rdbuf();
      std::ofstream(hba) << "local all " << kPasswordRole << " scram-sha-256\n" << rest.str();
    }
    if (!ctl("start")) {
      why_ = "pg_ctl start failed (" + (dir_ / "log").string() + ")";
      return false;
    }
    watchdog(bin);
    if (!run((bin / "createdb").string() + " -h " + dir_.string() + " -U postgres furrow")) {
      why_ = "createdb failed";
      return false;
    }
    // Stored as SCRAM whatever the server's default (md5 before PostgreSQL 14, which the
    // scram-sha-256 line above would refuse); -X: no ~/.psqlrc.
    if (!run((bin / "psql").string() + " -X -h " + dir_.string() + " -U postgres -d furrow -c \"SET password_encryption = 'scram-sha-256'; CREATE ROLE " +
             kPasswordRole + " LOGIN PASSWORD '" + kPassword + "'\"")) {
      why_ = "creating the password role failed";
      return false;
    }
    return true;
  }

  // A child that waits for this process to end (the pipe's write end closes with it), then
  // stops the server and removes its folder.
  void watchdog(const std::filesystem::path& bin) {
    int fd[2];
    if (::pipe(fd) != 0) return;
    const std::string stop = as_server_user((bin / "pg_ctl").string() + " -D " + (dir_ / "data").string() + " -m immediate -w stop") +
                             " >/dev/null 2>&1; rm -rf " + dir_.string();
    const pid_t pid = ::fork();
    if (pid == 0) {
      ::close(fd[1]);
      ::setsid();  // not killed with the test's process group
      char c;
      while (::read(fd[0], &c, 1) > 0) {
      }
      ::execl("/bin/sh", "sh", "-c", stop.c_str(), static_cast<char*>(nullptr));
      ::_exit(1);
    }
    ::close(fd[0]);
    ::fcntl(fd[1], F_SETFD, FD_CLOEXEC);  // programs the tests run do not hold the server up
  }

  bool ok_ = false;
  std::string why_;
  std::filesystem::path dir_;
  std::string pg_ctl_, psql_, options_;
};

}  // namespace furrow::test
