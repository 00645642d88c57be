// Finding and loading libmocap_torch.so (see torch_module.h).
#include "denoise/torch_module.h"

#include <dlfcn.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cstdlib>
#include <filesystem>

#include "ik/input_error.h"

namespace mocap {
namespace {

std::atomic<const TorchModule*> loaded_module{nullptr};
std::mutex load_mutex;
int pending_threads = 0;  // SetTorchThreads before the module is loaded; under load_mutex

std::string ExecutableDir() {
  std::error_code ec;
  const std::filesystem::path exe = std::filesystem::read_symlink("/proc/self/exe", ec);
  return ec ? std::string() : exe.parent_path().string();
}

}  // namespace

std::vector<std::string> TorchModuleCandidates(const char* env_override,
                                               const std::string& executable_dir) {
  if (env_override != nullptr && env_override[0] != '\0') return {env_override};
  std::vector<std::string> paths;
  auto add = [&](const std::filesystem::path& path) {
    const std::string p = path.lexically_normal().string();
    if (std::find(paths.begin(), paths.end(), p) == paths.end()) paths.push_back(p);
  };
  if (!executable_dir.empty()) {
    const std::filesystem::path dir(executable_dir);
    add(dir / MOCAP_TORCH_MODULE_NAME);
    add(dir / MOCAP_TORCH_MODULE_FROM_BINDIR / MOCAP_TORCH_MODULE_NAME);
  }
  add(MOCAP_TORCH_MODULE_BUILD_PATH);
  add(MOCAP_TORCH_MODULE_INSTALL_PATH);
  return paths;
}

const TorchModule* LoadTorchModule(const std::vector<std::string>& candidates) {
  std::string tried;
  for (const std::string& path : candidates) {
    std::error_code ec;
    if (!std::filesystem::is_regular_file(path, ec)) {
      tried += (tried.empty() ? "" : ", ") + path;
      continue;
    }
    // Never closed: the module's code runs until exit (networks, their destructors).
    void* handle = dlopen(path.c_str(), RTLD_LAZY | RTLD_LOCAL);
    if (handle == nullptr) {
      const char* error = dlerror();
      throw InputError(path, std::string("cannot load the libtorch module: ") +
                                 (error != nullptr ? error : "dlopen failed"));
    }
    void* symbol = dlsym(handle, kTorchModuleEntry);
    if (symbol == nullptr) {
      throw InputError(path,
                       std::string("not a mocapd libtorch module (no ") + kTorchModuleEntry + ")");
    }
    const TorchModule* module = reinterpret_cast<TorchModuleEntry>(symbol)(kTorchModuleAbi);
    if (module == nullptr || std::string(module->version()) != MOCAP_TORCH_MODULE_VERSION) {
      throw InputError(path, std::string("a libtorch module of another mocapd build (") +
                                 (module != nullptr ? module->version() : "another interface") +
                                 ", this program is " + MOCAP_TORCH_MODULE_VERSION + ")");
    }
    return module;
  }
  throw InputError(MOCAP_TORCH_MODULE_NAME,
                   "not found, tried " + tried +
                       " (it is needed to create, load or train a denoiser model; "
                       "MOCAPD_TORCH_MODULE gives its path)");
}

void ProvideTorchModule(const TorchModule* module) { loaded_module.store(module); }

bool TorchModuleLoaded() { return loaded_module.load() != nullptr; }

const TorchModule& Torch() {
  if (const TorchModule* module = loaded_module.load()) return *module;
  std::lock_guard<std::mutex> lock(load_mutex);
  if (const TorchModule* module = loaded_module.load()) return *module;
  const TorchModule* module =
      LoadTorchModule(TorchModuleCandidates(std::getenv("MOCAPD_TORCH_MODULE"), ExecutableDir()));
  if (pending_threads > 0) module->SetThreads(pending_threads);
  loaded_module.store(module);
  return *module;
}

void SetTorchThreads(int threads) {
  threads = std::max(1, threads);
  {
    // Before the module is loaded nothing runs on libtorch: Torch() applies it when it loads.
    std::lock_guard<std::mutex> lock(load_mutex);
    if (!TorchModuleLoaded()) {
      pending_threads = threads;
      return;
    }
  }
  Torch().SetThreads(threads);
}

int TorchThreads() {
  {
    std::lock_guard<std::mutex> lock(load_mutex);
    if (!TorchModuleLoaded()) return pending_threads > 0 ? pending_threads : 1;
  }
  return Torch().Threads();
}

}  // namespace mocap

#if defined(__SANITIZE_ADDRESS__)
// Sanitizer builds: libtorch's thread-local storage is dynamic TLS once it is dlopened (it was
// static TLS while programs linked it), and this toolchain's LeakSanitizer misreads glibc 2.36's
// dynamic TLS blocks: its exit-time scan crashed ("Tracer caught signal 11") in every test that
// ran libtorch (google/sanitizers#1322). Not tracking dynamic TLS avoids that; the static TLS,
// stacks and heap are still scanned. ASAN_OPTIONS from the environment still override this.
extern "C" __attribute__((visibility("default"))) const char* __asan_default_options() {
  return "intercept_tls_get_addr=0";
}
#endif
