#include "common/hdf5.hpp"

#include <cstdio>
#include <filesystem>

namespace enduring::h5 {

std::recursive_mutex& library_mutex() {
  static std::recursive_mutex m;
  return m;
}

namespace {

void check(herr_t status, const std::string& what) {
  const LibraryLock lock;
  if (status < 0)
    throw Error("HDF5: " + what + " failed");
}

hid_t check_id(hid_t id, const std::string& what) {
  const LibraryLock lock;
  if (id < 0)
    throw Error("HDF5: " + what + " failed");
  return id;
}

Handle make_space(const Shape& shape) {
  const LibraryLock lock;
  return {check_id(H5Screate_simple(static_cast<int>(shape.size()), shape.data(), nullptr),
                   "dataspace"),
          H5Sclose};
}

hsize_t product(const Shape& s) {
  const LibraryLock lock;
  hsize_t n = 1;
  for (auto d : s)
    n *= d;
  return n;
}

// Creates intermediate groups as needed.
Handle link_create_plist() {
  const LibraryLock lock;
  Handle lcpl{check_id(H5Pcreate(H5P_LINK_CREATE), "link plist"), H5Pclose};
  check(H5Pset_create_intermediate_group(lcpl.id(), 1), "intermediate groups");
  return lcpl;
}

void delete_attr_if_present(hid_t obj, const std::string& name) {
  const LibraryLock lock;
  if (H5Aexists(obj, name.c_str()) > 0)
    check(H5Adelete(obj, name.c_str()), "delete attribute " + name);
}

Handle open_attr(hid_t obj, const std::string& name) {
  const LibraryLock lock;
  if (H5Aexists(obj, name.c_str()) <= 0)
    throw Error("HDF5: attribute '" + name + "' is missing");
  return {check_id(H5Aopen(obj, name.c_str(), H5P_DEFAULT), "open attribute " + name), H5Aclose};
}

} // namespace

void quiet_errors() {
  const LibraryLock lock;
  H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
}

// ---------------------------------------------------------------- Series
Series::Series(Handle dataset, Shape row_shape, hid_t /*type*/)
    : dataset_(std::move(dataset)), row_shape_(std::move(row_shape)) {
  const LibraryLock lock;
  Handle space{check_id(H5Dget_space(dataset_.id()), "series space"), H5Sclose};
  Shape dims(row_shape_.size() + 1);
  H5Sget_simple_extent_dims(space.id(), dims.data(), nullptr);
  rows_ = dims[0];
}

std::size_t Series::row_size() const {
  const LibraryLock lock;
  return static_cast<std::size_t>(product(row_shape_));
}

void Series::append_raw(const void* row, hid_t memtype) {
  const LibraryLock lock;
  Shape dims{rows_ + 1};
  dims.insert(dims.end(), row_shape_.begin(), row_shape_.end());
  check(H5Dset_extent(dataset_.id(), dims.data()), "extend series");
  Handle file_space{check_id(H5Dget_space(dataset_.id()), "series space"), H5Sclose};
  Shape start(dims.size(), 0), count = dims;
  start[0] = rows_;
  count[0] = 1;
  check(H5Sselect_hyperslab(file_space.id(), H5S_SELECT_SET, start.data(), nullptr, count.data(),
                            nullptr),
        "select row");
  Handle mem_space = make_space(count);
  check(H5Dwrite(dataset_.id(), memtype, mem_space.id(), file_space.id(), H5P_DEFAULT, row),
        "append row");
  ++rows_;
}

void Series::truncate(hsize_t rows) {
  const LibraryLock lock;
  if (rows >= rows_)
    return;
  Shape dims{rows};
  dims.insert(dims.end(), row_shape_.begin(), row_shape_.end());
  check(H5Dset_extent(dataset_.id(), dims.data()), "truncate series");
  rows_ = rows;
}

// ---------------------------------------------------------------- Location
void Location::remove(const std::string& path) const {
  const LibraryLock lock;
  if (has(path))
    check(H5Ldelete(id(), path.c_str(), H5P_DEFAULT), "remove " + path);
}

bool Location::has(const std::string& path) const {
  const LibraryLock lock;
  // Check each prefix so that a missing parent is not an error.
  std::size_t pos = 0;
  while (true) {
    pos = path.find('/', pos + 1);
    std::string prefix = path.substr(0, pos);
    if (!prefix.empty() && prefix != "/" && H5Lexists(id(), prefix.c_str(), H5P_DEFAULT) <= 0)
      return false;
    if (pos == std::string::npos)
      return true;
  }
}

Location Location::group(const std::string& path) const {
  const LibraryLock lock;
  if (has(path))
    return open_group(path);
  Handle lcpl = link_create_plist();
  return Location(
      Handle{check_id(H5Gcreate2(id(), path.c_str(), lcpl.id(), H5P_DEFAULT, H5P_DEFAULT),
                      "create group " + path),
             H5Gclose});
}

Location Location::open_group(const std::string& path) const {
  const LibraryLock lock;
  if (!has(path))
    throw Error("HDF5: group '" + path + "' is missing");
  return Location(
      Handle{check_id(H5Gopen2(id(), path.c_str(), H5P_DEFAULT), "open group " + path), H5Gclose});
}

void Location::write_raw(const std::string& name, const void* data, std::size_t n,
                         const Shape& shape, hid_t type) const {
  const LibraryLock lock;
  if (product(shape) != n)
    throw Error("HDF5: dataset '" + name + "': shape does not match data size");
  if (has(name))
    check(H5Ldelete(id(), name.c_str(), H5P_DEFAULT), "replace dataset " + name);
  Handle space = make_space(shape);
  Handle lcpl = link_create_plist();
  Handle ds{check_id(H5Dcreate2(id(), name.c_str(), type, space.id(), lcpl.id(), H5P_DEFAULT,
                                H5P_DEFAULT),
                     "create dataset " + name),
            H5Dclose};
  if (n > 0)
    check(H5Dwrite(ds.id(), type, H5S_ALL, H5S_ALL, H5P_DEFAULT, data), "write dataset " + name);
}

Shape Location::dataset_shape(const std::string& name) const {
  const LibraryLock lock;
  if (!has(name))
    throw Error("HDF5: dataset '" + name + "' is missing");
  Handle ds{check_id(H5Dopen2(id(), name.c_str(), H5P_DEFAULT), "open dataset " + name), H5Dclose};
  Handle space{check_id(H5Dget_space(ds.id()), "dataset space"), H5Sclose};
  int rank = H5Sget_simple_extent_ndims(space.id());
  Shape dims(static_cast<std::size_t>(rank));
  H5Sget_simple_extent_dims(space.id(), dims.data(), nullptr);
  return dims;
}

void Location::read_raw(const std::string& name, void* data, hid_t type) const {
  const LibraryLock lock;
  Handle ds{check_id(H5Dopen2(id(), name.c_str(), H5P_DEFAULT), "open dataset " + name), H5Dclose};
  Handle space{check_id(H5Dget_space(ds.id()), "dataset space"), H5Sclose};
  if (H5Sget_simple_extent_npoints(space.id()) == 0)
    return;
  check(H5Dread(ds.id(), type, H5S_ALL, H5S_ALL, H5P_DEFAULT, data), "read dataset " + name);
}

Series Location::series(const std::string& name, const Shape& row_shape, hid_t type,
                        hsize_t chunk_rows) const {
  const LibraryLock lock;
  if (has(name))
    throw Error("HDF5: series '" + name + "' exists already");
  Shape dims{0}, maxdims{H5S_UNLIMITED}, chunk{chunk_rows};
  for (auto d : row_shape) {
    dims.push_back(d);
    maxdims.push_back(d);
    chunk.push_back(d);
  }
  Handle space{
      check_id(H5Screate_simple(static_cast<int>(dims.size()), dims.data(), maxdims.data()),
               "series dataspace"),
      H5Sclose};
  Handle dcpl{check_id(H5Pcreate(H5P_DATASET_CREATE), "dataset plist"), H5Pclose};
  check(H5Pset_chunk(dcpl.id(), static_cast<int>(chunk.size()), chunk.data()), "chunk");
  Handle lcpl = link_create_plist();
  Handle ds{
      check_id(H5Dcreate2(id(), name.c_str(), type, space.id(), lcpl.id(), dcpl.id(), H5P_DEFAULT),
               "create series " + name),
      H5Dclose};
  return Series(std::move(ds), row_shape, type);
}

Series Location::reopen_series(const std::string& name) const {
  const LibraryLock lock;
  Shape s = dataset_shape(name);
  Handle ds{check_id(H5Dopen2(id(), name.c_str(), H5P_DEFAULT), "open series " + name), H5Dclose};
  Shape row(s.begin() + 1, s.end());
  return Series(std::move(ds), row, H5T_NATIVE_DOUBLE);
}

void Location::attr(const std::string& name, double v) const {
  const LibraryLock lock;
  delete_attr_if_present(id(), name);
  Handle space{check_id(H5Screate(H5S_SCALAR), "scalar space"), H5Sclose};
  Handle a{check_id(H5Acreate2(id(), name.c_str(), H5T_NATIVE_DOUBLE, space.id(), H5P_DEFAULT,
                               H5P_DEFAULT),
                    "create attribute " + name),
           H5Aclose};
  check(H5Awrite(a.id(), H5T_NATIVE_DOUBLE, &v), "write attribute " + name);
}

void Location::attr(const std::string& name, std::int64_t v) const {
  const LibraryLock lock;
  delete_attr_if_present(id(), name);
  Handle space{check_id(H5Screate(H5S_SCALAR), "scalar space"), H5Sclose};
  Handle a{check_id(H5Acreate2(id(), name.c_str(), H5T_NATIVE_INT64, space.id(), H5P_DEFAULT,
                               H5P_DEFAULT),
                    "create attribute " + name),
           H5Aclose};
  check(H5Awrite(a.id(), H5T_NATIVE_INT64, &v), "write attribute " + name);
}

void Location::attr(const std::string& name, const std::string& v) const {
  const LibraryLock lock;
  delete_attr_if_present(id(), name);
  Handle type{check_id(H5Tcopy(H5T_C_S1), "string type"), H5Tclose};
  check(H5Tset_size(type.id(), v.size() + 1), "string size"); // room for the terminator
  check(H5Tset_cset(type.id(), H5T_CSET_UTF8), "string cset");
  Handle space{check_id(H5Screate(H5S_SCALAR), "scalar space"), H5Sclose};
  Handle a{check_id(H5Acreate2(id(), name.c_str(), type.id(), space.id(), H5P_DEFAULT, H5P_DEFAULT),
                    "create attribute " + name),
           H5Aclose};
  check(H5Awrite(a.id(), type.id(), v.c_str()), "write attribute " + name);
}

void Location::attr(const std::string& name, const std::vector<double>& v) const {
  const LibraryLock lock;
  delete_attr_if_present(id(), name);
  // An empty vector is a null dataspace (a simple one of extent 0 cannot hold an attribute).
  Handle space = v.empty() ? Handle{check_id(H5Screate(H5S_NULL), "null space"), H5Sclose}
                           : make_space(Shape{static_cast<hsize_t>(v.size())});
  Handle a{check_id(H5Acreate2(id(), name.c_str(), H5T_NATIVE_DOUBLE, space.id(), H5P_DEFAULT,
                               H5P_DEFAULT),
                    "create attribute " + name),
           H5Aclose};
  if (!v.empty())
    check(H5Awrite(a.id(), H5T_NATIVE_DOUBLE, v.data()), "write attribute " + name);
}

bool Location::has_attr(const std::string& name) const {
  const LibraryLock lock;
  return H5Aexists(id(), name.c_str()) > 0;
}

double Location::attr_double(const std::string& name) const {
  const LibraryLock lock;
  Handle a = open_attr(id(), name);
  double v = 0;
  check(H5Aread(a.id(), H5T_NATIVE_DOUBLE, &v), "read attribute " + name);
  return v;
}

std::int64_t Location::attr_int(const std::string& name) const {
  const LibraryLock lock;
  Handle a = open_attr(id(), name);
  std::int64_t v = 0;
  check(H5Aread(a.id(), H5T_NATIVE_INT64, &v), "read attribute " + name);
  return v;
}

std::string Location::attr_string(const std::string& name) const {
  const LibraryLock lock;
  Handle a = open_attr(id(), name);
  Handle type{check_id(H5Aget_type(a.id()), "attribute type"), H5Tclose};
  std::size_t n = H5Tget_size(type.id());
  if (H5Tget_class(type.id()) != H5T_STRING || H5Tis_variable_str(type.id()) > 0)
    throw Error("HDF5: attribute '" + name + "' is not a fixed-length string");
  std::string s(n, '\0');
  check(H5Aread(a.id(), type.id(), s.data()), "read attribute " + name);
  while (!s.empty() && s.back() == '\0')
    s.pop_back();
  return s;
}

std::vector<double> Location::attr_vector(const std::string& name) const {
  const LibraryLock lock;
  Handle a = open_attr(id(), name);
  Handle space{check_id(H5Aget_space(a.id()), "attribute space"), H5Sclose};
  std::vector<double> v(static_cast<std::size_t>(H5Sget_simple_extent_npoints(space.id())));
  if (!v.empty())
    check(H5Aread(a.id(), H5T_NATIVE_DOUBLE, v.data()), "read attribute " + name);
  return v;
}

// ---------------------------------------------------------------- File
namespace {
Handle file_access_plist() {
  const LibraryLock lock;
  Handle fapl{check_id(H5Pcreate(H5P_FILE_ACCESS), "file access plist"), H5Pclose};
  // The newest format keeps appends cheap and lets readers open the file while it grows.
  check(H5Pset_libver_bounds(fapl.id(), H5F_LIBVER_LATEST, H5F_LIBVER_LATEST), "libver");
  // Closing the file closes every object still open in it, so that commit() really releases
  // the file (and its lock) before the rename, whatever handles its users still hold.
  check(H5Pset_fclose_degree(fapl.id(), H5F_CLOSE_STRONG), "fclose degree");
  return fapl;
}
} // namespace

File File::create(const std::string& path) {
  const LibraryLock lock;
  quiet_errors();
  File f;
  f.path_ = path;
  f.part_path_ = path + ".part";
  Handle fapl = file_access_plist();
  hid_t id = H5Fcreate(f.part_path_.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, fapl.id());
  if (id < 0)
    throw Error("cannot create '" + f.part_path_ + "'");
  f.handle_ = Handle{id, H5Fclose};
  f.writing_ = true;
  f.attr("schema_version", schema_version);
  return f;
}

File File::reopen_part(const std::string& path) {
  const LibraryLock lock;
  quiet_errors();
  File f;
  f.path_ = path;
  f.part_path_ = path + ".part";
  Handle fapl = file_access_plist();
  hid_t id = H5Fopen(f.part_path_.c_str(), H5F_ACC_RDWR, fapl.id());
  if (id < 0)
    throw Error("cannot reopen '" + f.part_path_ + "'");
  f.handle_ = Handle{id, H5Fclose};
  f.writing_ = true;
  return f;
}

File File::open_read(const std::string& path) {
  const LibraryLock lock;
  quiet_errors();
  File f;
  f.path_ = path;
  if (!std::filesystem::exists(path))
    throw Error("file '" + path + "' does not exist");
  hid_t id = H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
  if (id < 0)
    throw Error("file '" + path + "' is not a readable HDF5 file");
  f.handle_ = Handle{id, H5Fclose};
  return f;
}

File::~File() = default;

void File::flush() const {
  const LibraryLock lock;
  if (handle_.valid())
    check(H5Fflush(id(), H5F_SCOPE_LOCAL), "flush");
}

void File::commit() {
  const LibraryLock lock;
  if (!writing_)
    return;
  flush();
  handle_.reset();
  std::filesystem::rename(part_path_, path_);
  writing_ = false;
}

} // namespace enduring::h5
