:- module(kb_strata,
          [ strata/3                % +Rules:list, -Strata:list, -Deps
          ]).
:- use_module(library(lists), [member/2, nth1/3, last/2]).
:- use_module(library(apply), [foldl/4, maplist/3]).
:- use_module(library(pairs), [group_pairs_by_key/2]).
:- use_module(library(assoc), [list_to_assoc/2, get_assoc/3]).
:- use_module(library(error), [domain_error/2]).
:- use_module(models, [condition_reads/2]).

/** <module> The sensor rules in strata

The sensor rules in force are applied stratum by stratum (kb_sensing): a
rule comes after every rule whose conclusions it reads, and strictly after
those it reads under negation (not, findall, forall); rules that read what
a rule of their own stratum concludes make it recursive (applied until
nothing new follows). A circle through negation has no order: an error
naming its rules.
*/

%!  strata(+Rules:list, -Strata:list, -Deps) is det.
%
%   Rules, each sensor(Name, Id, Data, Conclusion) in the order they are
%   in force, in Strata: a list of stratum(Recursive, Rules), Rules each
%   rule(Position, Name, Id, Data, Conclusion); Deps, what each rule reads
%   (deps(...): dep(pos|neg, Position) terms by rule), `none` for no rules.
%
%   @error domain_error(sensor_strata, Text) for a circle through negation.
strata([], [], none) :- !.
strata(Rules0, Strata, Deps1) :-
    findall(rule(Pos, Name, Id, Data, C),
            nth1(Pos, Rules0, sensor(Name, Id, Data, C)), Rules),
    length(Rules, N),
    producers(Rules, Producers),
    maplist(rule_deps(Producers), Rules, Deps),     % each a list of dep(pos|neg, Position)
    Deps1 =.. [deps|Deps],
    functor(Levels0, levels, N),
    forall(between(1, N, I), nb_setarg(I, Levels0, 0)),
    catch(levels(Deps1, N, Levels0, Levels), negative_cycle(Bad), circle(Rules, Bad)),
    findall(L-R, ( nth1(I, Rules, R), arg(I, Levels, L) ), ByLevel0),
    keysort(ByLevel0, ByLevel),        % stable: the order the rules came in
    group_levels(ByLevel, Groups),
    maplist(stratum(Deps1), Groups, Strata).

% Conclusions by name and arity, to find who can conclude a fact; an
% attribute's value (`arm = Place`) by its attribute too, so that a rule that
% reads `held_part = P` does not read every rule that concludes some `A = V`.
% (A read of a variable, holds(F), reads what every rule concludes.)
producers(Rules, Producers) :-
    findall(Key-Pos, ( member(rule(Pos, _, _, _, C), Rules), conclusion_key(C, Key) ), Pairs),
    findall(Pos, member(rule(Pos, _, _, _, _), Rules), All),
    msort(Pairs, Sorted),
    group_pairs_by_key(Sorted, Grouped),
    list_to_assoc(['$any'-All|Grouped], Producers).

conclusion_key(C, Key) :-
    functor(C, F, A),
    (   Key = F/A
    ;   C = (Attribute = _),
        (   atom(Attribute) -> Key = attribute(Attribute) ; Key = '$any_attribute' )
    ).

% The rules that may conclude what a read of F reads.
producer(Producers, F, P) :-
    (   var(F) -> Key = '$any'
    ;   F = (Attribute = _), atom(Attribute)
    ->  ( Key = attribute(Attribute) ; Key = '$any_attribute' )
    ;   callable(F) -> functor(F, Name, Arity), Key = Name/Arity
    ),
    get_assoc(Key, Producers, Ps),
    member(P, Ps).

rule_deps(Producers, rule(_, _, _, Data, _), Deps) :-
    condition_reads(Data, Reads),
    % by name and arity: a conclusion is a pattern (part_seen(Part, P))
    findall(dep(Sign, P),
            ( member(Read, Reads), Read =.. [Sign, F], producer(Producers, F, P) ),
            Deps0),
    sort(Deps0, Deps).

% Each rule's level: at least that of what it reads, above that of what
% it reads under negation. A level above the number of rules means a
% circle through negation.
levels(Deps, N, L0, L) :-
    functor(L1, levels, N),
    forall(between(1, N, I),
           ( arg(I, Deps, Ds),
             foldl(dep_level(L0), Ds, 0, V),
             nb_setarg(I, L1, V) )),
    (   L1 == L0
    ->  L = L1
    ;   arg(_, L1, V), V > N
    ->  findall(I, ( arg(I, L1, VI), VI > N ), Bad),
        throw(negative_cycle(Bad))
    ;   levels(Deps, N, L1, L)
    ).

circle(Rules, Positions) :-
    findall(Name, ( member(P, Positions), memberchk(rule(P, Name, _, _, _), Rules) ), Names),
    atomic_list_concat(Names, ', ', List),
    format(atom(M), "sensor rules ~w read what they conclude under negation (not, findall, forall): no order gives each all it asks about", [List]),
    domain_error(sensor_strata, M).

dep_level(Levels, dep(Sign, P), V0, V) :-
    arg(P, Levels, LP),
    (   Sign == neg -> V is max(V0, LP + 1) ; V is max(V0, LP) ).

group_levels([], []).
group_levels([L-R|T], [[R|Rs]|Gs]) :-
    same_level(L, T, Rs, Rest),
    group_levels(Rest, Gs).

same_level(L, [L1-R|T], [R|Rs], Rest) :- L1 == L, !, same_level(L, T, Rs, Rest).
same_level(_, Rest, [], Rest).

% The rules of a stratum apply in the order they came in. When a rule reads
% what a rule at its place or after it in the stratum concludes, one pass
% may not see it all: the stratum is applied until nothing new follows.
stratum(Deps, Rules, stratum(Recursive, Rules)) :-
    Rules = [rule(First, _, _, _, _)|_],
    last(Rules, rule(Last, _, _, _, _)),
    (   member(rule(P, _, _, _, _), Rules),
        arg(P, Deps, Ds),
        member(dep(pos, Q), Ds),
        Q >= P, Q >= First, Q =< Last,
        memberchk(rule(Q, _, _, _, _), Rules)
    ->  Recursive = true
    ;   Recursive = false
    ).
