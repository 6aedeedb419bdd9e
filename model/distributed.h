#pragma once
// Data-parallel training's process group: one rank of a c10d Gloo group
// (libtorch's own torch.distributed backend, on CPU), internal to
// libtb_model.so. model/training.h runs its data-parallel steps through it;
// the runners resolve rank, world size and the rendezvous from the
// environment (pipelines/training_run.h, docs/model.md "Data-parallel training")
// and pass them in the plugin's train request as "distributed".
//
// Rendezvous (where the ranks meet to exchange their addresses):
//   "file:///path/to/file"  a c10d FileStore on a file every rank can reach
//                           (one machine, or a shared file system); its
//                           folder is created; the file is removed when every
//                           rank has left cleanly. A stale file of a failed
//                           run must be removed before the next run.
//   "tcp://host:port"       a c10d TCPStore: rank 0 serves it on port, the
//                           others connect to host (torchrun's MASTER_ADDR,
//                           MASTER_PORT); with agent_store_prefix every rank
//                           is a client of the store torchrun's agent serves.
// The Gloo transport binds to 127.0.0.1 when the rendezvous is a loopback
// address, to GLOO_SOCKET_IFNAME's interface when that is set (as in
// PyTorch), else to the address this machine's hostname resolves to (127.0.0.1
// when it resolves to none).
//
// Every collective is blocking and runs with the group's timeout: a rank that
// does not arrive within timeout_s (at the rendezvous or at a collective)
// makes the others fail with a ModelError naming the rendezvous and the rank,
// never hang.
//
// Example (two processes, ranks 0 and 1):
//   DistributedOptions o;  o.rank = r;  o.world_size = 2;  o.rendezvous = "file:///tmp/rdv";
//   auto g = ProcessGroup::join(o);
//   at::Tensor t = at::full({3}, r + 1.0);  g->allreduce_sum(t);  // 3, 3, 3 on both

#include <cstdint>
#include <memory>
#include <string>

#include <ATen/core/Tensor.h>
#include <nlohmann/json.hpp>

namespace tb {

struct DistributedOptions {
  int rank = 0;            // this process's rank, in [0, world_size)
  int world_size = 1;      // ranks in all; 1: no process group (the single-process path)
  std::string rendezvous;  // "file://PATH" | "tcp://HOST:PORT" (needed when world_size > 1)
  double timeout_s = 300;  // rendezvous and collective timeout, > 0
  // tcp only: non-empty when the TCPStore already runs (torchrun's agent
  // store, TORCHELASTIC_USE_AGENT_STORE=True): every rank connects as a client
  // and uses the keys under this prefix ("/worker/attempt_N").
  std::string agent_store_prefix;

  bool enabled() const { return world_size > 1; }
  // Throws ConfigError naming the field and its value (rank outside
  // [0, world_size), world_size < 1, a rendezvous of another scheme, a tcp
  // address without a port, timeout_s <= 0).
  void check() const;
  // {"rank", "world_size", "rendezvous", "timeout_s", "agent_store_prefix"}; from_json reads any
  // subset (the others keep their defaults) and calls check(). `what` names
  // the source in messages.
  nlohmann::json to_json() const;
  static DistributedOptions from_json(const nlohmann::json& j, const std::string& what);
};

class ProcessGroup {
 public:
  // Joins the group (blocks until every rank has joined). Throws ModelError
  // "rank R of W: no rendezvous with the other ranks at RDV within T s ..."
  // when they do not arrive in time, or when the rendezvous cannot be opened.
  static std::unique_ptr<ProcessGroup> join(const DistributedOptions& options);
  ~ProcessGroup();
  ProcessGroup(const ProcessGroup&) = delete;
  ProcessGroup& operator=(const ProcessGroup&) = delete;

  int rank() const { return options_.rank; }
  int world_size() const { return options_.world_size; }
  const DistributedOptions& options() const { return options_; }

  // In place: t becomes the element-wise sum of every rank's t (same shape
  // and dtype on every rank; float32, float64 or int64, CPU). Every rank gets
  // the same bits. Throws ModelError when a rank fails or times out.
  void allreduce_sum(at::Tensor& t);
  // In place: every rank's t becomes rank root's (same shape and dtype).
  void broadcast(at::Tensor& t, int root = 0);
  // Rank root's text on every rank (any length).
  std::string broadcast_text(const std::string& text, int root = 0);
  void barrier();

 private:
  struct Impl;
  explicit ProcessGroup(const DistributedOptions& options);
  DistributedOptions options_;
  std::unique_ptr<Impl> impl_;
};

}  // namespace tb
