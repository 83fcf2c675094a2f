#include "furrow/terrain_db/pipeline.h"

#include <atomic>
#include <condition_variable>
#include <deque>
#include <mutex>
#include <optional>
#include <system_error>
#include <thread>

namespace furrow::tdb {

unsigned default_threads() {
  const unsigned n = std::thread::hardware_concurrency();
  return n == 0 ? 2 : n;
}

Status run_tile_pipeline(TerrainDb& db, std::uint64_t items, const TileProducer& produce, const PipelineOptions& options) {
  unsigned threads = resolve_threads(options.threads);
  const std::size_t window = options.window == 0 ? std::size_t{4} * threads : options.window;
  const std::size_t batch = std::max<std::size_t>(1, options.batch_tiles);

  std::mutex mu;
  std::condition_variable ready;     // a result arrived or a worker finished
  std::condition_variable has_room;  // the writer took results
  std::deque<std::vector<TileWrite>> done;
  std::optional<Error> failure;
  unsigned running = threads;
  std::atomic<std::uint64_t> next{0};
  std::atomic<bool> stop{false};

  auto worker = [&](unsigned index) {
    for (;;) {
      if (stop.load(std::memory_order_relaxed)) break;
      const std::uint64_t item = next.fetch_add(1, std::memory_order_relaxed);
      if (item >= items) break;
      Result<std::vector<TileWrite>> r = produce(item, index);
      std::unique_lock lock(mu);
      if (!r) {
        if (!failure) failure = std::move(r).error();
        stop = true;
        has_room.notify_all();  // workers waiting for room must see the stop
        break;
      }
      has_room.wait(lock, [&] { return done.size() < window || stop.load(); });
      if (stop) break;
      done.push_back(std::move(*r));
      ready.notify_one();
    }
    std::lock_guard lock(mu);
    --running;
    ready.notify_all();
  };

  std::vector<std::thread> pool;
  pool.reserve(threads);
  for (unsigned t = 0; t < threads; ++t) {
    try {
      pool.emplace_back(worker, t);
    } catch (const std::system_error&) {  // the system gives no more threads: run on those it gave
      std::lock_guard lock(mu);
      running -= threads - t;
      ready.notify_all();
      if (t == 0) return make_error(ErrorCode::kIo, "cannot start a worker thread");
      threads = t;
      break;
    }
  }

  std::vector<TileWrite> pending;
  std::uint64_t finished_items = 0, committed_items = 0;
  Status write_status;
  auto flush = [&]() {
    if (pending.empty()) return;
    write_status = db.write_tiles(pending);
    pending.clear();
    committed_items = finished_items;
    if (options.progress && write_status) options.progress(committed_items, items);
  };
  for (;;) {
    std::vector<TileWrite> got;
    {
      std::unique_lock lock(mu);
      ready.wait(lock, [&] { return !done.empty() || running == 0; });
      if (done.empty()) break;  // all workers finished
      got = std::move(done.front());
      done.pop_front();
      has_room.notify_one();
    }
    ++finished_items;
    for (auto& t : got) pending.push_back(std::move(t));
    if (pending.size() >= batch) flush();
    if (!write_status) {
      std::lock_guard lock(mu);
      stop = true;
      has_room.notify_all();
      break;
    }
  }
  if (write_status && !failure) flush();
  {
    std::lock_guard lock(mu);
    stop = true;
    has_room.notify_all();
  }
  for (auto& t : pool) t.join();
  if (!write_status) return write_status;
  if (failure) return std::move(*failure);
  if (committed_items != items && options.progress) options.progress(committed_items, items);
  return Status::Ok();
}

}  // namespace furrow::tdb
