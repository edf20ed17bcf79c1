#include "gpis/pipeline/batch.h"

#include <omp.h>

#include <algorithm>
#include <condition_variable>
#include <exception>
#include <list>
#include <memory>
#include <sstream>
#include <thread>

#include "gpis/error.h"
#include "gpis/grasp/grasp.h"
#include "gpis/grasp/grasp_candidates.h"
#include "gpis/pipeline/jaw_candidates.h"
#include "gpis/solvers/blas_threads.h"

namespace gpis::pipeline {
namespace {

using json = nlohmann::json;

// One object a worker process holds: its items, its fit, and its generated candidates.
struct ObjectState {
  enum class Fit { Pending, Running, Ready, Failed };
  ObjectAssignment assignment;
  std::size_t next = 0;         // assignment.items[next] is the next to hand out
  std::size_t outstanding = 0;  // handed out, not yet finished
  Fit fit = Fit::Pending;
  std::unique_ptr<FittedObject> fitted;
  std::string fit_error;
  std::vector<std::vector<grasp::GraspSpec>> candidates;  // per grasp entry (Candidates kind)
  std::vector<std::string> candidate_errors;              // per grasp entry
};

// Generated candidates of every Candidates entry: 2-D antipodal line pairs, 3-D parallel jaws
// (jaw_candidates.h); errors are kept per entry.
void generate_candidates(const ObjectEntry& entry, double friction, ObjectState& state) {
  state.candidates.assign(entry.grasps.size(), {});
  state.candidate_errors.assign(entry.grasps.size(), "");
  bool have_box = false;
  Eigen::Vector2d lo, hi;
  std::string box_error;
  for (std::size_t g = 0; g < entry.grasps.size(); ++g) {
    const auto& ge = entry.grasps[g];
    if (ge.kind != GraspEntry::Kind::Candidates) continue;
    try {
      if (state.fitted->workspace.dim() == 3) {
        JawCandidateOptions jo;
        jo.sampler.count = ge.count;
        jo.sampler.max_width = ge.jaw_width;
        jo.sampler.friction = friction;
        jo.sampler.torsion = grasp::soft_finger_torsion(
            friction, ge.patch_radius >= 0.0 ? ge.patch_radius : default_patch_radius(state.fitted->workspace));
        jo.sampler.seed = ge.seed;
        state.candidates[g] = jaw_candidates(*state.fitted, jo).result.candidates;
        grasp::set_candidate_points(state.candidates[g], ge.points);
        continue;
      }
      if (!have_box) {
        grasp::object_bounding_box(*state.fitted->gp, state.fitted->workspace, 25, lo, hi);
        have_box = true;
      }
      state.candidates[g] = grasp::antipodal_candidates(state.fitted->workspace, lo, hi, ge.count, friction, ge.seed);
      grasp::set_candidate_points(state.candidates[g], ge.points);
    } catch (const std::exception& e) {
      state.candidate_errors[g] = e.what();
    }
  }
}

// The result line of one item. Never throws for a failure of the item itself.
std::string run_item(const Manifest& manifest, std::size_t index, const ObjectState& state) {
  const Item& item = manifest.items[index];
  const ObjectEntry& entry = manifest.objects[item.object];
  const GraspEntry& ge = entry.grasps[item.grasp];
  json j;
  const bool no_candidate = state.fitted && ge.kind == GraspEntry::Kind::Candidates &&
                            state.candidate_errors[item.grasp].empty() &&
                            static_cast<std::size_t>(item.candidate) >= state.candidates[item.grasp].size();
  if (no_candidate) {
    // The 3-D sampler found fewer candidates than asked (e.g. a jaw narrower than the object): not a failure.
    j["outcome"] = "no_candidate";
    j["status"] = "no candidates: the sampler found " + std::to_string(state.candidates[item.grasp].size()) + " of " +
                  std::to_string(ge.count);
  } else try {
    if (!state.fitted) throw input_error(state.fit_error);
    const FittedObject& object = *state.fitted;
    grasp::GraspSpec spec;
    std::string source = manifest.path + ": " + item.key;
    switch (ge.kind) {
      case GraspEntry::Kind::Default: spec = default_grasp(object, manifest.settings.friction); break;
      case GraspEntry::Kind::File:
        spec = grasp::read_grasp_file(ge.path);
        source = ge.path;
        break;
      case GraspEntry::Kind::Inline: spec = grasp::parse_grasp_json(ge.text, source); break;
      case GraspEntry::Kind::Candidates:
        if (!state.candidate_errors[item.grasp].empty()) throw input_error(state.candidate_errors[item.grasp]);
        spec = state.candidates[item.grasp].at(static_cast<std::size_t>(item.candidate));
        break;
    }
    const auto result = run_grasp_job(object, spec, manifest.settings.job, source);
    j = grasp_report(object, spec, result, manifest.settings.job);
    j["outcome"] = "done";
  } catch (const std::exception& e) {
    j = json::object();
    j["outcome"] = "failed";
    j["error"] = dynamic_cast<const Error*>(&e) ? std::string(e.what()) : "internal error: " + std::string(e.what());
  }
  j["key"] = item.key;
  j["item"] = index;
  j["object_id"] = entry.id;
  j["grasp_id"] = ge.id;
  if (item.candidate >= 0) j["candidate"] = item.candidate;
  return j.dump();
}

// Hands out fit and grasp tasks to the threads of one process (see batch.h).
class Scheduler {
 public:
  Scheduler(const Manifest& manifest, WorkSource& source) : manifest_(manifest), source_(source) {}

  struct Task {
    std::shared_ptr<ObjectState> object;
    bool fit = false;
    std::size_t item = 0;
  };

  std::optional<Task> next() {
    std::unique_lock<std::mutex> lock(mutex_);
    for (;;) {
      if (stopped_) return std::nullopt;
      for (auto& o : objects_) {
        const bool fitted = o->fit == ObjectState::Fit::Ready || o->fit == ObjectState::Fit::Failed;
        if (fitted && o->next < o->assignment.items.size()) {
          ++o->outstanding;
          return Task{o, false, o->assignment.items[o->next++]};
        }
      }
      for (auto& o : objects_)
        if (o->fit == ObjectState::Fit::Pending) {
          o->fit = ObjectState::Fit::Running;
          return Task{o, true, 0};
        }
      if (!source_done_) {
        // Under the lock: a remote source's round trip is short, and a thread here has nothing else to do.
        auto a = source_.next();
        if (a && !a->items.empty()) {
          // Another piece of an object this process holds joins its fit.
          auto held = std::find_if(objects_.begin(), objects_.end(),
                                   [&](const auto& o) { return o->assignment.object == a->object; });
          if (held != objects_.end()) {
            auto& items = (*held)->assignment.items;
            items.insert(items.end(), a->items.begin(), a->items.end());
          } else {
            auto o = std::make_shared<ObjectState>();
            o->assignment = std::move(*a);
            objects_.push_back(std::move(o));
          }
        } else if (!a) {
          source_done_ = true;
        }
        continue;
      }
      bool fitting = false;
      for (auto& o : objects_) fitting |= o->fit == ObjectState::Fit::Running;
      if (!fitting) return std::nullopt;  // the rest is in other threads' hands
      changed_.wait(lock);
    }
  }

  void fit(const Task& task) {
    auto& o = *task.object;
    const ObjectEntry& entry = manifest_.objects[o.assignment.object];
    std::unique_ptr<FittedObject> fitted;
    std::string error;
    try {
      FitSettings fs = manifest_.settings.fit;
      fs.seed = manifest_.settings.job.seed;
      fs.threads = 1;
      fitted = std::make_unique<FittedObject>(fit_object(entry.source, fs));
    } catch (const Error& e) {
      error = e.what();
    } catch (const std::exception& e) {
      error = "internal error: " + std::string(e.what());
    }
    if (fitted) {
      o.fitted = std::move(fitted);
      generate_candidates(entry, manifest_.settings.friction, o);
    }
    std::lock_guard<std::mutex> lock(mutex_);
    o.fit_error = error;
    o.fit = o.fitted ? ObjectState::Fit::Ready : ObjectState::Fit::Failed;
    changed_.notify_all();
  }

  void finished(const Task& task) {
    std::lock_guard<std::mutex> lock(mutex_);
    auto& o = *task.object;
    --o.outstanding;
    if (o.next == o.assignment.items.size() && o.outstanding == 0) objects_.remove(task.object);  // frees the fit
  }

  void stop() {
    std::lock_guard<std::mutex> lock(mutex_);
    stopped_ = true;
    changed_.notify_all();
  }

 private:
  const Manifest& manifest_;
  WorkSource& source_;
  std::list<std::shared_ptr<ObjectState>> objects_;
  bool source_done_ = false, stopped_ = false;
  std::mutex mutex_;
  std::condition_variable changed_;
};

}  // namespace

ManifestSource::ManifestSource(const Manifest& manifest, const ResultLog* already_finished, int consumers)
    : consumers_(static_cast<std::size_t>(std::max(1, consumers))) {
  for (std::size_t o = 0; o < manifest.objects.size(); ++o) {
    ObjectAssignment a;
    a.object = o;
    for (std::size_t item : manifest.object_items[o])
      if (!already_finished || !already_finished->finished(item)) a.items.push_back(item);
    pending_items_ += a.items.size();
    if (!a.items.empty()) queue_.push_back(std::move(a));
  }
}

std::optional<ObjectAssignment> ManifestSource::next() {
  std::lock_guard<std::mutex> lock(mutex_);
  if (next_ >= queue_.size()) return std::nullopt;
  const ObjectAssignment& current = queue_[next_];
  const std::size_t remaining_objects = queue_.size() - next_, left = current.items.size() - offset_;
  std::size_t take = left;
  if (remaining_objects < consumers_) take = (left + consumers_ - 1) / consumers_;
  ObjectAssignment piece;
  piece.object = current.object;
  piece.items.assign(current.items.begin() + static_cast<std::ptrdiff_t>(offset_),
                     current.items.begin() + static_cast<std::ptrdiff_t>(offset_ + take));
  offset_ += take;
  if (offset_ == current.items.size()) {
    ++next_;
    offset_ = 0;
  }
  return piece;
}

BatchProgress::BatchProgress(std::size_t total) : total_(total), start_(std::chrono::steady_clock::now()) {}

void BatchProgress::add(bool failed) {
  ++done_;
  if (failed) ++failed_;
}

double BatchProgress::seconds() const {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
}

std::string BatchProgress::line() const {
  const std::size_t done = done_, failed = failed_;
  const double s = seconds(), rate = s > 0 ? static_cast<double>(done) / s : 0.0;
  std::ostringstream out;
  out.precision(3);
  out << done << "/" << total_ << " items, " << failed << " failed, " << rate << " items/s";
  if (done > 0 && done < total_) out << ", about " << static_cast<long>(static_cast<double>(total_ - done) / rate + 0.5) << " s left";
  return out.str();
}

void LogSink::deliver(std::size_t item, const std::string& line) {
  log_.append(item, line);
  progress_.add(is_failed_line(line));
}


void run_worker(const Manifest& manifest, WorkSource& source, ResultSink& sink, const WorkerOptions& options) {
  if (options.threads < 1) throw usage_error("--threads must be >= 1");
  const solvers::BlasThreads blas(1);  // parallelism is across items (see batch.h)
  Scheduler scheduler(manifest, source);
  std::exception_ptr failure;
  std::mutex failure_mutex;
  auto work = [&] {
    omp_set_num_threads(1);
    try {
      while (auto task = scheduler.next()) {
        if (task->fit) {
          scheduler.fit(*task);
          continue;
        }
        const std::string line = run_item(manifest, task->item, *task->object);
        sink.deliver(task->item, line);
        scheduler.finished(*task);
      }
    } catch (...) {
      {
        std::lock_guard<std::mutex> lock(failure_mutex);
        if (!failure) failure = std::current_exception();
      }
      scheduler.stop();
    }
  };
  std::vector<std::thread> pool;
  for (int t = 0; t < options.threads; ++t) pool.emplace_back(work);
  for (auto& t : pool) t.join();
  if (failure) std::rethrow_exception(failure);
}

}  // namespace gpis::pipeline
