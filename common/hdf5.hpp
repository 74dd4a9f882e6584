// Thin RAII over the HDF5 C API: files, groups, datasets, extendible time series and
// attributes. A file being written lives at NAME.part and is renamed to NAME by commit(),
// so a killed run never replaces a finished file; series are flushed as they grow so a
// .part file left by a killed run is still readable.
#pragma once

#include <hdf5.h>

#include <mutex>

#include <cstdint>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

namespace enduring::h5 {

/// Version of the run-file schema written as the attribute /schema_version (docs/hdf5.md).
inline constexpr int schema_version = 1;

class Error : public std::runtime_error {
public:
  using std::runtime_error::runtime_error;
};

using Shape = std::vector<hsize_t>;

/// Owns one hid_t and closes it with the matching H5?close.
/// The HDF5 library of Debian's openmpi build is not thread-safe (H5_HAVE_THREADSAFE unset), and
/// `enduring validate --jobs N` runs cases in threads of one process that read and write run
/// files at the same time: every call into the library in this wrapper holds this process-wide
/// recursive mutex (a nested call of the wrapper takes it again), and so does closing a handle.
/// Code outside common/hdf5 must not call the HDF5 C API directly.
std::recursive_mutex& library_mutex();
struct LibraryLock {
  LibraryLock() { library_mutex().lock(); }
  ~LibraryLock() { library_mutex().unlock(); }
  LibraryLock(const LibraryLock&) = delete;
  LibraryLock& operator=(const LibraryLock&) = delete;
};

class Handle {
public:
  using Closer = herr_t (*)(hid_t);
  Handle() = default;
  Handle(hid_t id, Closer closer) : id_(id), closer_(closer) {}
  Handle(const Handle&) = delete;
  Handle& operator=(const Handle&) = delete;
  Handle(Handle&& o) noexcept : id_(std::exchange(o.id_, -1)), closer_(o.closer_) {}
  Handle& operator=(Handle&& o) noexcept {
    if (this != &o) {
      reset();
      id_ = std::exchange(o.id_, -1);
      closer_ = o.closer_;
    }
    return *this;
  }
  ~Handle() { reset(); }
  hid_t id() const { return id_; }
  bool valid() const { return id_ >= 0; }
  void reset() {
    if (id_ >= 0 && closer_) {
      const LibraryLock lock;
      closer_(id_);
    }
    id_ = -1;
  }

private:
  hid_t id_ = -1;
  Closer closer_ = nullptr;
};

template <typename T> hid_t native_type();
template <> inline hid_t native_type<double>() {
  return H5T_NATIVE_DOUBLE;
}
template <> inline hid_t native_type<std::int64_t>() {
  return H5T_NATIVE_INT64;
}
template <> inline hid_t native_type<std::uint64_t>() {
  return H5T_NATIVE_UINT64;
}
template <> inline hid_t native_type<std::int32_t>() {
  return H5T_NATIVE_INT32;
}

/// An extendible dataset of shape [rows, row_shape...], grown one row at a time.
class Series {
public:
  Series() = default;
  Series(Handle dataset, Shape row_shape, hid_t type);
  /// Appends one row of prod(row_shape) values.
  template <typename T> void append(const T* row) { append_raw(row, native_type<T>()); }
  template <typename T> void append(const std::vector<T>& row) { append(row.data()); }
  hsize_t rows() const { return rows_; }
  std::size_t row_size() const;
  /// Drops the rows from `rows` on (a restart continues from an earlier checkpoint).
  void truncate(hsize_t rows);

private:
  void append_raw(const void* row, hid_t memtype);
  Handle dataset_;
  Shape row_shape_;
  hsize_t rows_ = 0;
};

/// A file or a group: a place that holds groups, datasets and attributes.
class Location {
public:
  hid_t id() const { return handle_.id(); }
  bool has(const std::string& path) const;
  /// Unlinks the object at path (no error if it is missing).
  void remove(const std::string& path) const;

  /// Opens the group at path, creating it (and its parents) if needed.
  Location group(const std::string& path) const;
  /// Opens an existing group; throws Error naming it if it is missing.
  Location open_group(const std::string& path) const;

  template <typename T>
  void write(const std::string& name, const std::vector<T>& data, const Shape& shape) const {
    write_raw(name, data.data(), data.size(), shape, native_type<T>());
  }
  template <typename T> void write(const std::string& name, const std::vector<T>& data) const {
    write(name, data, Shape{static_cast<hsize_t>(data.size())});
  }
  /// Reads a whole dataset; shape receives its dimensions if given.
  template <typename T> std::vector<T> read(const std::string& name, Shape* shape = nullptr) const {
    std::vector<T> out;
    Shape s = dataset_shape(name);
    std::size_t n = 1;
    for (auto d : s)
      n *= d;
    out.resize(n);
    read_raw(name, out.data(), native_type<T>());
    if (shape)
      *shape = s;
    return out;
  }
  Shape dataset_shape(const std::string& name) const;

  /// Creates an extendible, chunked dataset of shape [0, row_shape...].
  Series series(const std::string& name, const Shape& row_shape, hid_t type = H5T_NATIVE_DOUBLE,
                hsize_t chunk_rows = 256) const;
  /// Reopens an existing extendible dataset for appending (restart).
  Series reopen_series(const std::string& name) const;

  void attr(const std::string& name, double v) const;
  void attr(const std::string& name, std::int64_t v) const;
  void attr(const std::string& name, int v) const { attr(name, static_cast<std::int64_t>(v)); }
  void attr(const std::string& name, const std::string& v) const;
  void attr(const std::string& name, const char* v) const { attr(name, std::string(v)); }
  void attr(const std::string& name, const std::vector<double>& v) const;
  bool has_attr(const std::string& name) const;
  double attr_double(const std::string& name) const;
  std::int64_t attr_int(const std::string& name) const;
  std::string attr_string(const std::string& name) const;
  std::vector<double> attr_vector(const std::string& name) const;

protected:
  Location() = default;
  explicit Location(Handle h) : handle_(std::move(h)) {}
  void write_raw(const std::string& name, const void* data, std::size_t n, const Shape& shape,
                 hid_t type) const;
  void read_raw(const std::string& name, void* data, hid_t type) const;
  Handle handle_;
};

/// A run file. create() writes NAME.part; commit() flushes, closes and renames to NAME.
class File : public Location {
public:
  static File create(const std::string& path);
  /// Reopens NAME.part (a checkpointed run being continued) for appending.
  static File reopen_part(const std::string& path);
  static File open_read(const std::string& path);
  File(File&&) = default;
  File& operator=(File&&) = default;
  ~File();
  void flush() const;
  /// Finishes the file: close and rename NAME.part -> NAME.
  void commit();
  const std::string& path() const { return path_; }
  const std::string& part_path() const { return part_path_; }

private:
  File() = default;
  std::string path_, part_path_;
  bool writing_ = false;
};

/// Silences HDF5's own error printing; errors surface as h5::Error instead.
void quiet_errors();

} // namespace enduring::h5
