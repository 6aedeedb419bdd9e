#include "model/distributed.h"

#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>

#include <ATen/ATen.h>
#include <fmt/format.h>
#include <torch/csrc/distributed/c10d/FileStore.hpp>
#include <torch/csrc/distributed/c10d/PrefixStore.hpp>
#include <torch/csrc/distributed/c10d/ProcessGroupGloo.hpp>
#include <torch/csrc/distributed/c10d/TCPStore.hpp>

#include "core/error.h"

namespace tb {

namespace {

constexpr const char* kFile = "file://";
constexpr const char* kTcp = "tcp://";

bool has_prefix(const std::string& s, const char* p) { return s.rfind(p, 0) == 0; }

// "host", port of "tcp://host:port" ("[::1]:port" for IPv6); port 0 when absent.
std::pair<std::string, int> host_port(const std::string& rendezvous) {
  const std::string rest = rendezvous.substr(std::string(kTcp).size());
  const auto colon = rest.rfind(':');
  if (colon == std::string::npos || colon == 0 || colon + 1 == rest.size()) return {rest, 0};
  std::string host = rest.substr(0, colon);
  if (host.size() > 2 && host.front() == '[' && host.back() == ']') host = host.substr(1, host.size() - 2);
  const std::string port = rest.substr(colon + 1);
  if (port.find_first_not_of("0123456789") != std::string::npos || port.size() > 5) return {host, 0};
  const int p = std::atoi(port.c_str());
  return {host, p >= 1 && p <= 65535 ? p : 0};
}

bool loopback(const std::string& host) { return host == "localhost" || has_prefix(host, "127.") || host == "::1"; }

// The first line of a libtorch / Gloo message (they append a backtrace).
std::string first_line(const char* what) {
  std::string s = what;
  const auto nl = s.find('\n');
  return nl == std::string::npos ? s : s.substr(0, nl);
}

std::shared_ptr<::gloo::transport::Device> gloo_device(const std::string& host) {
  if (const char* ifname = std::getenv("GLOO_SOCKET_IFNAME"); ifname != nullptr && ifname[0] != '\0') {
    return ::c10d::ProcessGroupGloo::createDeviceForInterface(ifname);
  }
  if (!loopback(host)) {
    char name[256] = {};
    if (::gethostname(name, sizeof(name) - 1) == 0 && name[0] != '\0') {
      try {
        return ::c10d::ProcessGroupGloo::createDeviceForHostname(name);
      } catch (const std::exception&) {
        // the hostname resolves to no address of this machine: loopback
      }
    }
  }
  return ::c10d::ProcessGroupGloo::createDeviceForHostname("127.0.0.1");
}

}  // namespace

void DistributedOptions::check() const {
  TB_CHECK(world_size >= 1, ConfigError, "distributed: world_size {} is not at least 1", world_size);
  TB_CHECK(rank >= 0 && rank < world_size, ConfigError, "distributed: rank {} is outside [0, {}) (the world size)",
           rank, world_size);
  TB_CHECK(std::isfinite(timeout_s) && timeout_s > 0, ConfigError, "distributed: timeout_s {} is not positive",
           timeout_s);
  if (world_size == 1 && rendezvous.empty()) return;
  if (has_prefix(rendezvous, kFile)) {
    TB_CHECK(rendezvous.size() > std::string(kFile).size(), ConfigError,
             "distributed: the rendezvous '{}' names no file", rendezvous);
    return;
  }
  TB_CHECK(has_prefix(rendezvous, kTcp), ConfigError,
           "distributed: the rendezvous '{}' is neither file://PATH nor tcp://HOST:PORT", rendezvous);
  const auto [host, port] = host_port(rendezvous);
  TB_CHECK(!host.empty() && port > 0, ConfigError,
           "distributed: the rendezvous '{}' is not tcp://HOST:PORT with a port in [1, 65535]", rendezvous);
}

nlohmann::json DistributedOptions::to_json() const {
  nlohmann::json j = {{"rank", rank}, {"world_size", world_size}, {"rendezvous", rendezvous}, {"timeout_s", timeout_s}};
  if (!agent_store_prefix.empty()) j["agent_store_prefix"] = agent_store_prefix;
  return j;
}

DistributedOptions DistributedOptions::from_json(const nlohmann::json& j, const std::string& what) {
  DistributedOptions o;
  TB_CHECK(j.is_object(), ConfigError, "{}: not a JSON object", what);
  try {
    for (const auto& [k, v] : j.items()) {
      if (k == "rank") {
        o.rank = v.get<int>();
      } else if (k == "world_size") {
        o.world_size = v.get<int>();
      } else if (k == "rendezvous") {
        o.rendezvous = v.get<std::string>();
      } else if (k == "timeout_s") {
        o.timeout_s = v.get<double>();
      } else if (k == "agent_store_prefix") {
        o.agent_store_prefix = v.get<std::string>();
      } else {
        throw ConfigError(
            fmt::format("{}: unknown key '{}' (rank, world_size, rendezvous, timeout_s, agent_store_prefix)", what, k));
      }
    }
  } catch (const nlohmann::json::exception& e) {
    throw ConfigError(fmt::format("{}: {}", what, e.what()));
  }
  o.check();
  return o;
}

struct ProcessGroup::Impl {
  c10::intrusive_ptr<::c10d::Store> store;
  c10::intrusive_ptr<::c10d::ProcessGroupGloo> group;
};

ProcessGroup::ProcessGroup(const DistributedOptions& options) : options_(options), impl_(std::make_unique<Impl>()) {}

ProcessGroup::~ProcessGroup() = default;

std::unique_ptr<ProcessGroup> ProcessGroup::join(const DistributedOptions& o) {
  o.check();
  TB_CHECK(o.enabled(), ConfigError, "distributed: a process group needs world_size > 1, not {}", o.world_size);
  std::unique_ptr<ProcessGroup> g(new ProcessGroup(o));
  const auto timeout = std::chrono::milliseconds(static_cast<std::int64_t>(std::ceil(o.timeout_s * 1000)));
  std::string host;
  try {
    if (has_prefix(o.rendezvous, kFile)) {
      const std::filesystem::path file = o.rendezvous.substr(std::string(kFile).size());
      if (file.has_parent_path()) std::filesystem::create_directories(file.parent_path());
      g->impl_->store = c10::make_intrusive<::c10d::FileStore>(file.string(), o.world_size);
    } else {
      int port = 0;
      std::tie(host, port) = host_port(o.rendezvous);
      ::c10d::TCPStoreOptions so;
      so.port = static_cast<std::uint16_t>(port);
      so.isServer = o.rank == 0 && o.agent_store_prefix.empty();
      // Gloo's rendezvous below waits for every rank (within the timeout);
      // the store's own wait for its clients would add a second timeout.
      so.waitWorkers = false;
      so.timeout = timeout;
      g->impl_->store = c10::make_intrusive<::c10d::TCPStore>(host, so);
      if (!o.agent_store_prefix.empty()) {
        g->impl_->store = c10::make_intrusive<::c10d::PrefixStore>(o.agent_store_prefix, g->impl_->store);
      }
    }
    g->impl_->store->setTimeout(timeout);
    auto options = ::c10d::ProcessGroupGloo::Options::create(timeout);
    options->devices.push_back(gloo_device(host));
    options->threads = 1;  // one collective at a time (blocking)
    g->impl_->group = c10::make_intrusive<::c10d::ProcessGroupGloo>(g->impl_->store, o.rank, o.world_size, options);
  } catch (const std::exception& e) {
    throw ModelError(fmt::format(
        "rank {} of {}: no rendezvous with the other ranks at {} within {:g} s ({}); start every rank with the same "
        "world size and rendezvous (a file store of a failed run must be removed first)",
        o.rank, o.world_size, o.rendezvous, o.timeout_s, first_line(e.what())));
  }
  return g;
}

namespace {

template <typename F>
void collective(const DistributedOptions& o, const char* what, F&& f) {
  try {
    f();
  } catch (const std::exception& e) {
    throw ModelError(
        fmt::format("rank {} of {}: {} through {} failed ({}); another rank stopped or did not answer "
                    "within {:g} s",
                    o.rank, o.world_size, what, o.rendezvous, first_line(e.what()), o.timeout_s));
  }
}

}  // namespace

void ProcessGroup::allreduce_sum(at::Tensor& t) {
  TB_CHECK(t.is_contiguous() && t.device().is_cpu(), InternalError, "allreduce: a contiguous CPU tensor is needed");
  collective(options_, "an all-reduce", [&] {
    std::vector<at::Tensor> ts = {t};
    impl_->group->allreduce(ts)->wait();
  });
}

void ProcessGroup::broadcast(at::Tensor& t, int root) {
  TB_CHECK(t.is_contiguous() && t.device().is_cpu(), InternalError, "broadcast: a contiguous CPU tensor is needed");
  collective(options_, "a broadcast", [&] {
    std::vector<at::Tensor> ts = {t};
    ::c10d::BroadcastOptions bo;
    bo.rootRank = root;
    impl_->group->broadcast(ts, bo)->wait();
  });
}

std::string ProcessGroup::broadcast_text(const std::string& text, int root) {
  at::Tensor n = at::full({1}, rank() == root ? static_cast<std::int64_t>(text.size()) : 0, at::kLong);
  broadcast(n, root);
  const std::int64_t size = n.item<std::int64_t>();
  if (size == 0) return "";
  at::Tensor bytes = at::zeros({size}, at::kByte);
  if (rank() == root) std::memcpy(bytes.data_ptr<std::uint8_t>(), text.data(), text.size());
  broadcast(bytes, root);
  return std::string(reinterpret_cast<const char*>(bytes.data_ptr<std::uint8_t>()), static_cast<std::size_t>(size));
}

void ProcessGroup::barrier() {
  collective(options_, "a barrier", [&] { impl_->group->barrier()->wait(); });
}

}  // namespace tb
