!-------------------------------------------------------------------------!
! toystar's reader for the Phantom peer row (benchmarks/phantom_peer.py). !
! Written for toystar, not part of Phantom: it is copied into a scratch   !
! copy of a Phantom tree the user names, and built there.                 !
!-------------------------------------------------------------------------!
module analysis
!
! Writes DUMPFILE.toystar beside each dump it is given: the time on the
! first line, then x y z vx vy vz h rho per particle (rho = m (hfact/h)^3,
! Phantom's density by definition), in full precision, for phantom_peer.py
! to compare with toystar.
!
 implicit none
 character(len=20), parameter, public :: analysistype = 'toystar_peer'
 public :: do_analysis

 private

contains

subroutine do_analysis(dumpfile,num,xyzh,vxyzu,particlemass,npart,time,iunit)
 use part, only:rhoh
 character(len=*), intent(in) :: dumpfile
 integer,          intent(in) :: num,npart,iunit
 real,             intent(in) :: xyzh(:,:),vxyzu(:,:)
 real,             intent(in) :: particlemass,time
 integer, parameter :: iout = 42
 integer :: i

 open(unit=iout,file=trim(dumpfile)//'.toystar',status='replace',action='write')
 write(iout,'(es25.17)') time
 do i = 1,npart
    write(iout,'(8es25.17)') xyzh(1:3,i),vxyzu(1:3,i),xyzh(4,i),rhoh(xyzh(4,i),particlemass)
 enddo
 close(iout)

end subroutine do_analysis

end module analysis
